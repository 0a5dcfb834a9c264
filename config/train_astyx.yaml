# The real-radar model (issue 10): the tiny conditional U-Net with an occupancy head, on a
# ground-referenced BEV window (heights above the ground under the radar: the same slice of
# the world on every mount), trained on Astyx HiRes2019 frames 0-299, validated on 300-399.
# Frames 400-545 are the reserved test set: never in a data list here.
# Data: fetch github:under-the-radar/radar_dataset_astyx and extract dataset_astyx_hires2019/
# into data/astyx/ (models/README.md).
# radar-diffusion train --config config/train_astyx.yaml [--resume]
bev:
  num_frames: 5
  z_reference: ground
  z_range: [-0.3, 2.2]   # the paper's 2.5 m window, as VoD's radar-frame -0.8..1.7 sits on VoD
  gamma: -0.3
  radar_height: 0.47     # the mount assumed when a caller gives none (View-of-Delft's)
model:
  kind: diffusion
  preset: tiny
  prediction: x0
  occupancy_head: true
  input_channels: [range]  # the network learns range-dependent behaviour from crops too
loss:
  objective: masked
  space: x0
  normalize: mask
  w: 0.1                 # the height channel: heights where LiDAR is; blank is decided by BCE
  occupancy_weight: 1.0
  occupancy_dilation: 1  # LiDAR within one pixel (0.12 m) counts as a hit
train:
  data: [data/astyx/dataset_astyx_hires2019#0:300]
  val_data: [data/astyx/dataset_astyx_hires2019#300:400]
  out_dir: runs/astyx
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 1.0e-4
  iterations: 3000
  ema_decay: 0.998
  bf16: auto           # bf16 autocast where the CPU has it natively (AMX, AVX512-BF16), else fp32
  seed: 0
  log_every: 50
  ckpt_every: 250
  val_every: 500
  val_frames: 32
  val_steps: 1
inference:
  steps: 1
  threshold: 1.0         # every pixel the occupancy keeps becomes a point
  occupancy_threshold: 0.5
