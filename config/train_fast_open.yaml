# Stage 5 candidate C: the default's weights (stage 4, `runs/stage4/last.pt`, i.e.
# `git show 9a4a7e5:checkpoints/radar_diffusion_astyx_fast_last.pt`) trained 2,000 iterations
# more on stage 4's recipe with the View-of-Delft-like street canyons of data/sim_vod/train
# (5 frames and 1 frame) swapped for clips with open sides, at the same weight:
#   radar-diffusion simulate --out data/sim_open/train_low --frames 600 --clips 12 \
#       --sim-seed 4301 --profile vod --open-sides 0.5
#   radar-diffusion train --config config/train_fast_open.yaml [--resume]
# Why, the rule fixed before the run and what it did: docs/tuning/single_frame_low_mount_2026-12-22.md ("Lever 4").
extends: train_fast_attr.yaml
model:
  input_channels: [range, mount, history]
train:
  data:
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/sim_open/train_low
  - data/sim5/train_low
  - data/sim5/train_high
  - data/sim_open/train_low@1
  - data/sim5/train_high@1
  - data/sim5/train_low@3
  out_dir: runs/fast_open
  init_from: runs/stage4/last.pt
  seed: 6
  attribute_dropout: 0.0  # no rcs or doppler input: nothing to blank
