# Stage 5 arm I: arm H (config/train_fast_delft1_cos.yaml: the cosine schedule, single frames
# of Delft-like streets) with the simulated high-mount pairs anchored to the shipped default's
# own occupancy (train.anchor), so that what the run teaches the low mount does not move the
# high mount's simulated drives, where H lost 2.4 % CD with 5 frames. The Astyx pairs keep
# radar_diffusion_astyx_sharp.ts as their teacher (candidate D anchored them too, and lost
# Astyx). Same rule as F, G and H (docs/tuning/cosine_continuation_2026-12-23.md), written
# before the run.
#   radar-diffusion train --config config/train_fast_delft1_anchor.yaml [--resume]
extends: train_fast_delft1_cos.yaml
train:
  out_dir: runs/fast_delft1_anchor
  anchor: models/radar_diffusion_astyx_fast.ts
  anchor_data:
  - data/sim5/train_high
  - data/sim5/train_high@1
