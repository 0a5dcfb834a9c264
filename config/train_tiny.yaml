# The shipped CPU model: tiny U-Net, x0 prediction, masked objective, 128 x 128 crops, bf16.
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
  # occupied when its chance of holding a LiDAR point exceeds w / (1 + w): w = 0.5 keeps pixels
  # above 1/3. (Averaging each part over its own mask multiplies w by the target/blank ratio,
  # ~1/60 in these BEVs, and fills the image; the paper's w = 2 here would keep only pixels
  # above 2/3.) See models/README.md.
  normalize: pixels
  w: 0.5
  space: x0
train:
  data: [data/sim/train]
  val_data: [data/sim/val]
  out_dir: runs/tiny
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 1.5e-4
  iterations: 40000
  ema_decay: 0.999
  bf16: auto           # bf16 autocast where the CPU has it natively (AMX, AVX512-BF16), else fp32
  seed: 0
  log_every: 50
  ckpt_every: 250
  val_every: 1000
  val_frames: 16
  val_steps: 5
inference:
  sampler: fewstep_posterior
  steps: 5
  threshold: 20.0
