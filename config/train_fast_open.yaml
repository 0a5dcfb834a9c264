# Stage 5 candidate C: the default's weights (stage 4, `runs/stage4/last.pt`, i.e.
# `git show 9a4a7e5:checkpoints/radar_diffusion_astyx_fast_last.pt`) trained 2,000 iterations
# more on stage 4's recipe with the View-of-Delft-like street canyons of data/sim_vod/train
# (5 frames and 1 frame) swapped for clips with open sides, at the same weight:
#   radar-diffusion simulate --out data/sim_open/train_low --frames 600 --clips 12 \
#       --sim-seed 4301 --profile vod --open-sides 0.5
#   radar-diffusion train --config config/train_fast_open.yaml [--resume]
# Why, the rule fixed before the run and what it did: docs/tuning/single_frame_low_mount_2026-12-22.md ("Lever 4").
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
  occupancy_base: 7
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
    - data/astyx/dataset_astyx_hires2019#0:300
    - data/astyx/dataset_astyx_hires2019#0:300
    - data/sim_open/train_low
    - data/sim5/train_low
    - data/sim5/train_high
    - data/sim_open/train_low@1
    - data/sim5/train_high@1
    - data/sim5/train_low@3
  val_data: [data/sim5/val_low]
  out_dir: runs/fast_open
  init_from: runs/stage4/last.pt
  teacher: models/radar_diffusion_astyx_sharp.ts
  teacher_data: [data/astyx/dataset_astyx_hires2019#0:300]
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 5.0e-5
  iterations: 2000
  ema_decay: 0.999
  bf16: auto           # bf16 autocast where the CPU has it natively (AMX, AVX512-BF16), else fp32
  seed: 6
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
