# Output parameterisation at one short budget (issue 3): the same run three times, from
# scratch, changing only model.prediction:
#   for p in noise x0 v; do radar-diffusion train --config config/compare_prediction.yaml \
#       --set model.prediction=$p --set train.out_dir=runs/prediction/$p; done
# The loss is the same for all three (masked L1 on the x0 each output implies, w = 0.2), so
# only the output's conditioning differs. 64 x 64 crops keep it to minutes on a CPU.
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
  normalize: pixels
  w: 0.2
  space: x0
train:
  data: [data/sim/train]
  val_data: [data/sim/val]
  out_dir: runs/prediction/CHANGE_ME
  cache_dir: cache
  crop: 64
  batch_size: 8
  lr: 1.5e-4
  iterations: 1500
  ema_decay: 0.99
  bf16: auto           # bf16 autocast where the CPU has it natively (AMX, AVX512-BF16), else fp32
  seed: 0
  log_every: 50
  ckpt_every: 500
  val_every: 1500
  val_frames: 16
  val_steps: 1
inference:
  sampler: fewstep_posterior
  steps: 1
  threshold: 3.0
