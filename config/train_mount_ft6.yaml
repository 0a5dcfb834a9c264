# Candidate (issue 10's sim-test bullet): the shipped default (checkpoints/
# radar_diffusion_astyx_mount_last.pt) fine-tuned 3,000 more iterations with more *diverse*
# clean low-mount clips: 32 short clips of the sim test set's simulator (commit 89e8602) beside
# the 4 long ones the default saw. Why: more iterations on the same 4 clips (ft3) made the sim
# validation set worse, while the simulator-only model, better there, was trained on 8 clips;
# a few long clips teach those scenes, not the simulator. Beside real Astyx frames 0-299 (x4)
# and the VoD-like clips. Validated like the default (Astyx 300-399, VoD example frames, sim
# val, fresh clean and VoD-like samples).
#   git worktree add /tmp/oldsim 89e8602
#   (cd /tmp/oldsim && python -m radar_diffusion_ros.cli simulate \
#       --out "$OLDPWD/data/sim_old32/train" --frames 1600 --clips 32 --seed 5001)
#   radar-diffusion train --config config/train_mount_ft6.yaml [--resume]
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
    - data/sim_old32/train
  val_data: [data/astyx/dataset_astyx_hires2019#300:400]
  out_dir: runs/mount_ft6
  init_from: checkpoints/radar_diffusion_astyx_mount_last.pt
  cache_dir: cache
  crop: 128
  batch_size: 8
  lr: 1.0e-4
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
