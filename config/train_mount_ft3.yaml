# Candidate for issue 10's sim-test bullet: the shipped default (checkpoints/
# radar_diffusion_astyx_mount_last.pt) fine-tuned 3,000 more iterations at half the learning
# rate with the clean low-mount clips of the sim test set's simulator listed three times
# (data/sim_old/train; models/README.md has the commands that make every folder), so that the
# network learns to be sharp where low-mount radar is clean, beside the noisy VoD-like clips
# and real Astyx frames 0-299. Validated like the default (Astyx 300-399, VoD example frames,
# sim val).
#   radar-diffusion train --config config/train_mount_ft3.yaml [--resume]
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
    - data/sim_old/train
    - data/sim_old/train
    - data/sim_old/train
  val_data: [data/astyx/dataset_astyx_hires2019#300:400]
  out_dir: runs/mount_ft3
  init_from: checkpoints/radar_diffusion_astyx_mount_last.pt
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 5.0e-5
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
