# The fast model with the radar points' RCS and Doppler as inputs (issue 23's ablation):
# stage 3 (config/train_fast_distill.yaml, its runs/fast_distill/last.pt) with two more input
# channels, ``rcs`` (RCS rank per pixel) and ``doppler`` (speed over the ground per pixel,
# core.attributes), whose weights start at zero, so the run starts as the shipped model; each
# is blanked in 20 % of the samples so a driver without the fields still gets a good model.
# The ablation's other arm is the same run without them (models/README.md):
#   radar-diffusion train --config config/train_fast_attr.yaml [--resume]
#   radar-diffusion train --config config/train_fast_attr.yaml \
#       --set model.input_channels=[range,mount,history] --set train.out_dir=runs/abl_noattr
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
  input_channels: [range, mount, history, rcs, doppler]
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
    - data/sim_vod/train
    - data/sim5/train_low
    - data/sim5/train_high
    - data/sim_vod/train@1
    - data/sim5/train_high@1
    - data/sim5/train_low@3
  val_data: [data/sim5/val_low]
  out_dir: runs/abl_attr
  init_from: runs/fast_distill/last.pt
  teacher: models/radar_diffusion_astyx_sharp.ts
  teacher_data: [data/astyx/dataset_astyx_hires2019#0:300]
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 5.0e-5
  iterations: 2000
  ema_decay: 0.999
  bf16: auto           # bf16 autocast where the CPU has it natively (AMX, AVX512-BF16), else fp32
  seed: 5
  rollout: 0.3
  attribute_dropout: 0.2
  log_every: 50
  ckpt_every: 250
  val_every: 1000
  val_frames: 32
  val_steps: 1
inference:
  steps: 1
  threshold: 1.0
  occupancy_threshold: 0.3
