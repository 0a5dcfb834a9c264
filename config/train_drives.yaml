# The real-drive network: the default's high-mount network (stage 5, the file's
# `full_buffer` part) fine-tuned on the real Astyx drives of 0-299 at 2-5 frames in the buffer
# (`@drives`: LiDAR-odometry poses checked by the Doppler, the node's buffer rules), beside
# the simulated high-mount 5-frame clips and the single real frames it already knew. Every
# network of the default was trained on simulated buffers only, and on real drives each of
# them does worse with its buffer than with the newest frame alone (docs/decisions.md).
#   radar-diffusion train --config config/train_drives.yaml [--resume]
extends: train_fast_delft1_both.yaml
train:
  data:
  - data/astyx/dataset_astyx_hires2019#0:300@drives
  - data/astyx/dataset_astyx_hires2019#0:300@drives
  - data/astyx/dataset_astyx_hires2019#0:300@drives
  - data/astyx/dataset_astyx_hires2019#0:300@drives
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/sim5/train_high
  val_data: [data/astyx/dataset_astyx_hires2019#300:400@drives]
  init_from: models/radar_diffusion_astyx_fast.ts#2  # the high-mount network
  teacher: null
  teacher_data: []
  out_dir: runs/drives
  iterations: 1500
  lr: 3.0e-5
  lr_schedule: cosine
  warmup: 100
  seed: 11
  val_every: 500
  val_frames: 40
inference:  # the operating point of the network it starts from (export keeps it)
  occupancy_threshold: 0.27
  occupancy_threshold_by_mount: [[0.47, 0.09, 0.262, 0.262], [1.55, 0.035, 0.088, 0.1]]
  occupancy_steps: quantile_ranked
  occupancy_steps_quantile: 0.8
  keep_radar: true
  occupancy_far_range: [15.0, 30.0]
  occupancy_far_factor_by_mount: [[0.55, 1.0], [1.3, 4.0]]
  keep_radar_far_min: 0.04
