# The RCS/Doppler ablation's arm with attributes, again, on data whose RCS statistics match
# the real sets (the simulator's flat-surface RCS offset, docs/simulator.md "Radar
# attributes"): config/train_fast_attr.yaml with the same seeds' data made again by the
# current simulator into data/rcs/ (only the RCS column differs from data/sim5/:
#   radar-diffusion simulate --out data/rcs/train_low --frames 600 --clips 12 --sim-seed 4201 --profile vod
#   ... sim_vod_train (3101, vod), train_high (4202, astyx), val_low, val_high as in models/README.md)
# and its own pair cache. The arm without attributes reads no RCS, so it is the shipped model.
#   radar-diffusion train --config config/train_fast_attr_rcs.yaml [--resume]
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
    - data/rcs/sim_vod_train
    - data/rcs/train_low
    - data/rcs/train_high
    - data/rcs/sim_vod_train@1
    - data/rcs/train_high@1
    - data/rcs/train_low@3
  val_data: [data/rcs/val_low]
  out_dir: runs/abl_attr_rcs
  init_from: runs/fast_distill/last.pt
  teacher: models/radar_diffusion_astyx_sharp.ts
  teacher_data: [data/astyx/dataset_astyx_hires2019#0:300]
  cache_dir: cache_rcs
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
