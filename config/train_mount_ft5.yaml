# Candidate (issue 10): the shipped default (checkpoints/radar_diffusion_astyx_mount_last.pt)
# fine-tuned 2,500 more iterations at half the learning rate with three times the
# View-of-Delft-like simulated clips (a second, 36-clip sample, data/sim_vod60/train) and
# each VoD-like folder also as single snapshots (@1): the real VoD frames we validate on are
# single frames, while a node on a VoD car aggregates 5. Beside real Astyx frames 0-299 (x4)
# and the clean low-mount clips of the sim test set's simulator (data/sim_old/train).
#   radar-diffusion simulate --out data/sim_vod60/train --frames 1800 --clips 36 \
#       --sim-seed 3801 --profile vod
#   radar-diffusion train --config config/train_mount_ft5.yaml [--resume]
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
    - data/sim_vod/train@1
    - data/sim_vod60/train
    - data/sim_vod60/train@1
    - data/sim_old/train
  val_data: [data/astyx/dataset_astyx_hires2019#300:400]
  out_dir: runs/mount_ft5
  init_from: checkpoints/radar_diffusion_astyx_mount_last.pt
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 5.0e-5
  iterations: 2500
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
