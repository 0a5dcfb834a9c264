# Stage 6 arm P: stage 5 (the shipped default, runs/fast_delft1_both/last.pt =
# `git show 368c76d:checkpoints/radar_diffusion_astyx_fast_last.pt`) continued 2,000
# iterations on the same recipe (cosine from 3e-5), with 30 more low-mount street canyons as
# 5-frame clips (data/sim5/train2_low: `radar-diffusion simulate --out data/sim5/train2_low
# --frames 1200 --clips 30 --sim-seed 4203 --profile vod`) beside the 24 it had. Why: clip by
# clip, stage 5's 5-frame CD against the 5x5 dilation ranges from -56 % to +25 % over the
# 24 validation clips (docs/eval_fast8/pooled_low_5.md), and it loses most on streets unlike
# the 24 it was trained on (check3_low). Arm O added a different kind of street (open sides,
# cyclists) and only made the model more cautious; this arm adds more streets of the kind
# it is judged on. Rule, written before the run (docs/tuning/radar_floor_2026-12-23.md,
# "Arm P"): pooled over val_low, check_low and check3_low (benchmarks/clip_pooled.py), at
# each model's own best 5-frame threshold by the 5-frame rule (lowest pooled CD whose pooled
# UCD is at least 40 % below raw radar's), P must be at least 2 % below stage 5 on CD; the
# guards (val_low 1 frame at stage 5's density, val_high 5 frames, Astyx 300-399) within 2 %
# on CD and UCD, VoD CD no worse. Then data/sim5/check4_low (seed 4108) decides, once.
#   radar-diffusion train --config config/train_fast_stage6_streets.yaml [--resume]
extends: train_fast_delft1_both.yaml
train:
  init_from: runs/fast_delft1_both/last.pt
  data:
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/sim_vod/train
  - data/sim5/train_low
  - data/sim5/train2_low
  - data/sim5/train_high
  - data/sim5/train_high
  - data/sim_vod/train@1
  - data/sim_delft/train_low@1
  - data/sim5/train_high@1
  - data/sim5/train_low@3
  out_dir: runs/stage6_streets
