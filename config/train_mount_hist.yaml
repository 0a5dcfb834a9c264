# Candidate (issue 10's sim-test bullet): the shipped default (checkpoints/
# radar_diffusion_astyx_mount_last.pt) given a ``history`` input channel (the number of radar
# frames in the BEV / bev.num_frames; zero-initialised, so it starts out computing what the
# default computes) and fine-tuned 3,000 iterations on config/train_mount_ft6.yaml's data plus
# single View-of-Delft-like snapshots (data/sim_vod/train@1). Why: ft6's 32 fresh clean clips
# brought the 5-frame output to the simulator-only model's level but broke the single real
# View-of-Delft frames, since with only 5-frame low-mount clips in training nothing told the
# network a low-mount snapshot from a 5-frame buffer. Data: config/train_mount_ft6.yaml's
# commands.
#   radar-diffusion train --config config/train_mount_hist.yaml [--resume]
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
    - data/sim_vod/train
    - data/sim_old/train
    - data/sim_old32/train
    - data/sim_vod/train@1
  val_data: [data/astyx/dataset_astyx_hires2019#300:400]
  out_dir: runs/mount_hist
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
