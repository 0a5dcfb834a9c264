# Stage 5 control arm: the default's weights (stage 4, `runs/stage4/last.pt`, i.e.
# `git show 9a4a7e5:checkpoints/radar_diffusion_astyx_fast_last.pt`) trained 2,000 iterations
# more on stage 4's recipe unchanged: how far a plain continuation moves the operating point,
# against which candidates A-D (config/train_fast_{start,real,open,delft}.yaml) are read.
#   radar-diffusion train --config config/train_fast_cont.yaml [--resume]
# What it did: docs/tuning/single_frame_low_mount_2026-12-22.md ("The control arm").
extends: train_fast_attr.yaml
model:
  input_channels: [range, mount, history]
train:
  out_dir: runs/fast_cont
  init_from: runs/stage4/last.pt
  seed: 6
  attribute_dropout: 0.0  # no rcs or doppler input: nothing to blank
