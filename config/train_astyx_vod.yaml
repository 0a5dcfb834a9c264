# The shipped real-radar model, phase 2: config/train_astyx.yaml's run (3,000 iterations on
# Astyx HiRes2019 frames 0-299) fine-tuned jointly on the same Astyx frames and on simulated
# View-of-Delft-like clips (low radar, 64-beam LiDAR, 5-frame histories), so that one model
# serves a high single-frame 4D radar and a low multi-frame one. Validated on Astyx 300-399,
# the View-of-Delft example frames and the simulated validation set.
#   radar-diffusion simulate --out data/sim_vod/train --frames 600 --clips 12 --sim-seed 3101 --profile vod
#   radar-diffusion train --config config/train_astyx_vod.yaml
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
    - data/sim_vod/train
  val_data: [data/astyx/dataset_astyx_hires2019#300:400]
  init_from: runs/astyx/last.pt
  out_dir: runs/astyx_vod
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 5.0e-5
  iterations: 1500
  ema_decay: 0.998
  bf16: auto           # bf16 autocast where the CPU has it natively (AMX, AVX512-BF16), else fp32
  seed: 1
  log_every: 50
  ckpt_every: 250
  val_every: 500
  val_frames: 32
  val_steps: 1
inference:
  steps: 1
  threshold: 1.0
  occupancy_threshold: 0.5
