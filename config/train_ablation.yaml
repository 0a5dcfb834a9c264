# Table III ablation at a reduced CPU budget: 500 iterations from the shipped run's checkpoint,
# one change at a time, e.g.
#   radar-diffusion train --config config/train_ablation.yaml --set loss.w=2.0 \
#     --set train.out_dir=runs/ablation/w2
#   ... --set loss.objective=original --set train.out_dir=runs/ablation/original
#   ... --set bev.num_frames=1 --set train.out_dir=runs/ablation/frames1
# (`make ablation` runs them all and exports each). The reference row is the same 500
# iterations with nothing changed, so every row has the same budget.
# Data: make the simulated sets first (commands in models/README.md).
bev:
  num_frames: 5
sde:
  T: 100
  sigma: 50.0
  schedule: cosine
  eps: 0.005
model:
  kind: diffusion
  preset: tiny
  prediction: x0
loss:
  objective: masked
  # Both parts averaged over all pixels. With an L1 loss on x0 a pixel is then predicted
  # occupied when its chance of holding a LiDAR point exceeds w / (1 + w): w = 0.2 keeps pixels
  # above 1/6 (w = 0.5, the first phase, kept those above 1/3 and missed whole structures).
  # (Averaging each part over its own mask multiplies w by the target/blank ratio,
  # ~1/60 in these BEVs, and fills the image; the paper's w = 2 here would keep only pixels
  # above 2/3.) See models/README.md.
  normalize: pixels
  w: 0.2
  space: x0
train:
  data: [data/sim/train]
  val_data: [data/sim/val]
  out_dir: runs/ablation/CHANGE_ME
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 1.5e-4
  iterations: 500
  init_from: checkpoints/radar_diffusion_tiny_last.pt
  ema_decay: 0.99  # short runs: an EMA over ~100 iterations, not the starting weights
  bf16: auto           # bf16 autocast where the CPU has it natively (AMX, AVX512-BF16), else fp32
  seed: 0
  log_every: 50
  ckpt_every: 250
  val_every: 500
  val_frames: 16
  val_steps: 5
inference:
  sampler: fewstep_posterior
  steps: 5
  threshold: 20.0
