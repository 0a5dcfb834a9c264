# Candidate (session 8): config/train_history_anneal.yaml (1,500 iterations at 3e-5 from the
# shipped history model, the control) with the occupancy target on the LiDAR pixels
# themselves instead of their 3 x 3 dilation (loss.occupancy_dilation 0 instead of 1). Why:
# on sim val the simulator-only model's points lie much closer to the LiDAR (MHD 0.071 vs
# 0.129 m at p 0.3); a head taught "within one pixel of a LiDAR point" paints every thin
# structure three pixels wide.
#   radar-diffusion train --config config/train_history_exact.yaml [--resume]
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
  occupancy_dilation: 0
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
  out_dir: runs/history_exact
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
