# Stage 6 arm Q: stage 5 (runs/fast_delft1_both/last.pt = `git show
# 368c76d:checkpoints/radar_diffusion_astyx_fast_last.pt`) continued 2,000 iterations on its
# own data and schedule (cosine from 3e-5), on whole 256 x 256 BEVs (train.crop 256, batch 2:
# the same pixels per iteration as 8 crops of 128) instead of 128 x 128 crops. Why: the
# network has linear attention at its two lowest levels and in the middle, trained on
# 15 m crops and run on the whole 30 m window, so at inference it attends over four times
# the area it learned on; and where a facade ends can depend on what lies beyond a crop.
# Stage 5 fits its own training streets no better than fresh ones (docs/tuning/
# radar_floor_2026-12-23.md, "Arm P": data/sim5/train_low 14.4 % below the 5x5 dilation,
# val_low 12.6 %), so more streets do not help and the network's view might. Rule, written
# before the run: the rule of arm P (config/train_fast_stage6_streets.yaml): pooled over
# val_low, check_low and check3_low at each model's own best 5-frame threshold by the
# 5-frame rule, at least 2 % below stage 5 on CD; guards within 2 %; VoD CD no worse; then
# data/sim5/check4_low decides, once.
#   radar-diffusion train --config config/train_fast_stage6_full.yaml [--resume]
extends: train_fast_delft1_both.yaml
train:
  init_from: runs/fast_delft1_both/last.pt
  crop: 256
  batch_size: 2
  out_dir: runs/stage6_full
