# The mount-conditioned model of config/train_mount.yaml, started from the shipped Astyx run
# (checkpoints/radar_diffusion_astyx_last.pt; the new mount channel starts at zero weight) and
# fine-tuned 2,000 iterations on the same data.
# config/train_mount.yaml: the recipe of config/train_astyx.yaml with a ``mount`` input
# channel (the radar's height above the ground), trained on real Astyx HiRes2019 frames 0-299
# (a 1.55 m single-frame 4D radar; listed four times, ~45 % of the batches) beside simulated
# low-mount clips: View-of-Delft-like ones from today's simulator and clean ones from the
# simulator of the sim test set. No simulated high-mount clips, so that at 1.55 m the network
# learns real radar only. Validated on Astyx 300-399, the View-of-Delft example frames and the
# simulated validation set (models/README.md has the commands that make the data).
#   radar-diffusion train --config config/train_mount_ft.yaml [--resume]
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
  val_data: [data/astyx/dataset_astyx_hires2019#300:400]
  out_dir: runs/mount_ft
  init_from: checkpoints/radar_diffusion_astyx_last.pt
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 1.0e-4
  iterations: 2000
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
