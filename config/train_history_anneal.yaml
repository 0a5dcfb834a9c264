# Candidate (session 8): the shipped history model (train_mount_hist2.yaml, step 3,000)
# trained 1,500 more iterations on the same data at a lower learning rate (3e-5 instead of
# 1e-4). Why: every earlier fine-tune ran at one constant rate, and their differences on
# validation were of the size of run-to-run spread; a low-rate phase averages that spread
# out instead of drawing again.
#   radar-diffusion train --config config/train_history_anneal.yaml [--resume]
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
  out_dir: runs/history_anneal
  init_from: checkpoints/radar_diffusion_astyx_history_last.pt
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 3.0e-5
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
