# Stage 5 candidate: the default's weights (stage 4, `runs/stage4/last.pt`, i.e.
# `git show 9a4a7e5:checkpoints/radar_diffusion_astyx_fast_last.pt`) trained 2,000 iterations
# more with twice the low-mount inputs a filling buffer gives (1 and 2 radar frames: the
# node's first frames after a start or reset, and single-frame datasets). Everything else is
# stage 4's recipe. docs/tuning/single_frame_low_mount_2026-12-22.md says why and what it did:
#   radar-diffusion train --config config/train_fast_start.yaml [--resume]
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
  - data/sim_vod/train
  - data/sim5/train_low
  - data/sim5/train_high
  - data/sim_vod/train@1
  - data/sim5/train_high@1
  - data/sim5/train_low@3
  - data/sim5/train_low@1
  - data/sim5/train_low@2
  - data/sim_vod/train@2
  out_dir: runs/fast_start
  init_from: runs/stage4/last.pt
  seed: 6
  attribute_dropout: 0.0  # no rcs or doppler input: nothing to blank
