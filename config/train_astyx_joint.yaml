# The real-radar recipe of config/train_astyx.yaml, trained jointly on the realistic simulator
# (radar-diffusion simulate ... see models/README.md) and Astyx frames 0-299, the real frames
# listed three times so that they make ~40 % of the batches. Validated on Astyx 300-399.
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
  input_channels: [range]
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
    - data/sim_real/train
  val_data: [data/astyx/dataset_astyx_hires2019#300:400]
  out_dir: runs/astyx_joint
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
