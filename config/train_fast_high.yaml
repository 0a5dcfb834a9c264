# Stage 5 candidate of the fast model: stage 4 (the default, runs/abl_noattr/last.pt) with the
# high-mount 5-frame drives weighted up, a fresh high-mount sample among them, where the
# default is level with raw radar and behind the 5 x 5 dilation (docs/tuning/attributes_2026-12-18.md):
#   radar-diffusion simulate --out data/sim5/train_high2 --frames 600 --clips 12 --sim-seed 4203 --profile astyx
#   radar-diffusion train --config config/train_fast_high.yaml [--resume]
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
  - data/sim5/train_high2
  - data/sim5/train_high2
  - data/sim5/train_high
  val_data: [data/sim5/val_high]
  out_dir: runs/fast_high
  init_from: runs/abl_noattr/last.pt
  iterations: 1500
  seed: 6
  attribute_dropout: 0.0  # no rcs or doppler input: nothing to blank
