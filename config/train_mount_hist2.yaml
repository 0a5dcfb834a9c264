# Candidate: config/train_mount_hist.yaml with Astyx frames 0-299 listed six times instead of
# four (~33 % of the pairs instead of 25 %). Why: the history run fixed the single real
# View-of-Delft frames but lost Astyx CD (1.036 vs 0.988 at p 0.03); its single low-mount
# snapshots took batches from the only high-mount data.
#   radar-diffusion train --config config/train_mount_hist2.yaml [--resume]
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
  input_channels: [range, mount, history]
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
    - data/astyx/dataset_astyx_hires2019#0:300
    - data/astyx/dataset_astyx_hires2019#0:300
    - data/sim_vod/train
    - data/sim_old/train
    - data/sim_old32/train
    - data/sim_vod/train@1
  val_data: [data/astyx/dataset_astyx_hires2019#300:400]
  out_dir: runs/mount_hist2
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
