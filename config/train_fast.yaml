# Stage 1 of the fast model (models/README.md): a U-Net that
# folds 2 x 2 pixels into channels at its input (model.stem_stride 2: every level at half
# the resolution, 2.7 GFLOP per 256 x 256 forward instead of 10.4) trained from scratch on
# 5-frame buffers at both mounts beside single real frames, with a distance-aware occupancy
# target (loss.occupancy_softness): CD and UCD charge a near miss by its distance.
#   radar-diffusion train --config config/train_fast.yaml --set train.iterations=6000 [--resume]
# (stage 2, config/train_fast_base.yaml, starts from its 6,000-iteration checkpoint)
# Data (models/README.md): Astyx fetched to data/astyx, the simulated clips of
#   radar-diffusion simulate --out data/sim_vod/train --frames 600 --clips 12 --sim-seed 3101 --profile vod
#   radar-diffusion simulate --out data/sim5/train_low --frames 600 --clips 12 --sim-seed 4201 --profile vod
#   radar-diffusion simulate --out data/sim5/train_high --frames 600 --clips 12 --sim-seed 4202 --profile astyx
bev:
  num_frames: 5
  z_reference: ground
  z_range: [-0.3, 2.2]
  gamma: -0.3
  radar_height: 0.47
model:
  kind: diffusion
  preset: custom
  nf: 16
  ch_mult: [1, 2, 4, 8]
  num_res_blocks: 1
  attention: true
  stem_stride: 2
  prediction: x0
  occupancy_head: true
  input_channels: [range, mount, history]
loss:
  objective: masked
  space: x0
  normalize: mask
  w: 0.1
  occupancy_weight: 1.0
  occupancy_softness: 0.2
train:
  data:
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
  val_data: [data/sim5/val_low]
  out_dir: runs/fast
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 1.0e-4
  iterations: 12000
  ema_decay: 0.999
  bf16: auto           # bf16 autocast where the CPU has it natively (AMX, AVX512-BF16), else fp32
  seed: 3
  rollout: 0.3
  log_every: 50
  ckpt_every: 250
  val_every: 1000
  val_frames: 32
  val_steps: 1
inference:
  steps: 1
  threshold: 1.0
  occupancy_threshold: 0.3
