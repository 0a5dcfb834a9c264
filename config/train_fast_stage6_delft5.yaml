# Stage 6 arm O: stage 5 (the shipped default, runs/fast_delft1_both/last.pt =
# `git show 368c76d:checkpoints/radar_diffusion_astyx_fast_last.pt`) continued 2,000 iterations on
# the same recipe (cosine from 3e-5), with the Delft-like streets' 5-frame clips
# (data/sim_delft/train_low: open sides, parked bicycles, cyclists) added beside the street
# canyons' 5-frame clips, not in their place. Why: on a third fresh low-mount set
# (data/sim5/check3_low, seed 4107, made after stage 5 shipped) both stage 4 and stage 5 lose
# to the 5x5 dilation with 5 frames (stage 5 0.427 / 0.288, dilation 0.409 / 0.277). In the
# clips they lose, the model draws whole facades where the LiDAR sees only pieces: the
# canyons' prior. Rule, written before the run: screened with candidate_eval.sh (SCALES) and
# on check3_low beside stage 5; taken to the card only if check3_low improves by at least
# 3 % on CD with UCD no worse, and every screened row is within 2 % of stage 5 (the low mount
# at stage 5's density). check3_low then counts as a validation set, and a fourth fresh
# drive set decides.
#   radar-diffusion train --config config/train_fast_stage6_delft5.yaml [--resume]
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
  - data/sim_delft/train_low
  - data/sim5/train_high
  - data/sim5/train_high
  - data/sim_vod/train@1
  - data/sim_delft/train_low@1
  - data/sim5/train_high@1
  - data/sim5/train_low@3
  out_dir: runs/stage6_delft5
