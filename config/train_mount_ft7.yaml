# Candidate (issue 10): as config/train_mount_ft6.yaml (32 more clean low-mount clips), and
# the 36 more View-of-Delft-like clips of ft5 (data/sim_vod60/train, 5-frame only), so that
# both low-mount regimes gain scene diversity in the same proportion and the network cannot
# trade one for the other by count.
#   radar-diffusion simulate --out data/sim_vod60/train --frames 1800 --clips 36 \
#       --sim-seed 3801 --profile vod
#   radar-diffusion train --config config/train_mount_ft7.yaml [--resume]
bev:
  num_frames: 5
  z_reference: ground
  z_range: [-0.3, 2.2]
  gamma: -0.3
  radar_height: 0.47
model:
  kind: diffusion
  preset: tiny
  prediction: x0
  occupancy_head: true
  input_channels: [range, mount]
loss:
  objective: masked
  space: x0
  normalize: mask
  w: 0.1
  occupancy_weight: 1.0
  occupancy_dilation: 1
train:
  data:
    - data/astyx/dataset_astyx_hires2019#0:300
    - data/astyx/dataset_astyx_hires2019#0:300
    - data/astyx/dataset_astyx_hires2019#0:300
    - data/astyx/dataset_astyx_hires2019#0:300
    - data/sim_vod/train
    - data/sim_vod60/train
    - data/sim_old/train
    - data/sim_old32/train
  val_data: [data/astyx/dataset_astyx_hires2019#300:400]
  out_dir: runs/mount_ft7
  init_from: checkpoints/radar_diffusion_astyx_mount_last.pt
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
  threshold: 1.0
  occupancy_threshold: 0.5
