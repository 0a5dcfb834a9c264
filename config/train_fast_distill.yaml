# Stage 3 of the fast model (models/README.md): stage 2 (config/train_fast_base.yaml, its
# runs/fast_base/last.pt) distilled from the previous default on the real frames: on the
# Astyx pairs the occupancy target is radar_diffusion_astyx_sharp.ts's one-step occupancy
# (train.teacher), which learnt far more from Astyx than a new network can in a few thousand
# iterations; the simulated 5-frame pairs keep the LiDAR target.
#   radar-diffusion train --config config/train_fast_distill.yaml [--resume]
extends: train_fast_base.yaml
train:
  out_dir: runs/fast_distill
  init_from: runs/fast_base/last.pt
  teacher: models/radar_diffusion_astyx_sharp.ts
  teacher_data: ['data/astyx/dataset_astyx_hires2019#0:300']
  iterations: 3000
