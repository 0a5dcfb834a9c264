# Stage 5 candidate D: the default's weights (stage 4, `runs/stage4/last.pt`, i.e.
# `git show 9a4a7e5:checkpoints/radar_diffusion_astyx_fast_last.pt`) trained 2,000 iterations
# more with two changes to stage 4's recipe:
# - the View-of-Delft-like street canyons of data/sim_vod/train (5 frames and 1 frame) swapped,
#   at the same weight, for streets with what View-of-Delft's own labels are full of: parked
#   bicycles and racks, cyclists, and open sides (squares, parks, quays):
#     radar-diffusion simulate --out data/sim_delft/train_low --frames 600 --clips 12 \
#         --sim-seed 4401 --profile vod --open-sides 0.5 --parked-bicycles 0.6 --cyclists 3
# - an anchor: on the real Astyx frames and the simulated high-mount clips the occupancy
#   target is the shipped default's own (train.teacher), so what the run learns at the low
#   mount does not drift the high mount's operating point (candidates A-C all did).
#   radar-diffusion train --config config/train_fast_delft.yaml [--resume]
# The rule fixed before the run and what it did: docs/tuning/single_frame_low_mount_2026-12-22.md
# ("Lever 6").
extends: train_fast_attr.yaml
model:
  input_channels: [range, mount, history]
train:
  data:
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/sim_delft/train_low
  - data/sim5/train_low
  - data/sim5/train_high
  - data/sim_delft/train_low@1
  - data/sim5/train_high@1
  - data/sim5/train_low@3
  teacher: models/radar_diffusion_astyx_fast.ts
  teacher_data:
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/sim5/train_high
  - data/sim5/train_high@1
  out_dir: runs/fast_delft
  init_from: runs/stage4/last.pt
  seed: 6
  attribute_dropout: 0.0  # no rcs or doppler input: nothing to blank
