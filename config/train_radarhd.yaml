# The RadarHD-style baseline (issue 6): a one-pass U-Net (tiny backbone) on the same BEV input
# and LiDAR target as the diffusion model, 0.9 BCE + 0.1 Dice on occupancy plus L1 on height.
# Trained by the same command: radar-diffusion train --config config/train_radarhd.yaml
# Data: the simulated sets of models/README.md. Lion instead of RadarHD's Adam, like ours, so
# the optimiser is not the difference between the two.
bev:
  num_frames: 5
model:
  kind: radarhd
  preset: tiny
train:
  data: [data/sim/train]
  val_data: [data/sim/val]
  out_dir: runs/radarhd
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 1.5e-4
  iterations: 4000
  ema_decay: 0.999
  bf16: auto           # bf16 autocast where the CPU has it natively (AMX, AVX512-BF16), else fp32
  seed: 0
  log_every: 50
  ckpt_every: 250
  val_every: 1000
  val_frames: 16
  val_steps: 1
inference:
  steps: 1
