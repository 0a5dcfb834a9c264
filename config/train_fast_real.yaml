# Stage 5 candidate B: the default's weights (stage 4, `runs/stage4/last.pt`) trained 2,000
# iterations more with the real Astyx frames weighted 12x instead of 6x (half of the pairs);
# everything else is stage 4's recipe (docs/tuning/single_frame_low_mount_2026-12-22.md):
#   radar-diffusion train --config config/train_fast_real.yaml [--resume]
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
  out_dir: runs/fast_real
  init_from: runs/stage4/last.pt
  seed: 6
  attribute_dropout: 0.0  # no rcs or doppler input: nothing to blank
