# Stage 2 of the fast model (models/README.md): the stage-1 network of config/train_fast.yaml
# (its runs/fast/last.pt after 6,000 iterations) with its occupancy logit made a residual on
# the classical prior (model.occupancy_base 7: the 7 x 7 dilation of the radar's occupied
# pixels, about the 5 x 5 dilation at 0.2 m of the classical rows), so it starts as that
# dilation and learns what to prune and fill; Astyx weighted as in the shipped default.
#   radar-diffusion train --config config/train_fast_base.yaml [--resume]
extends: train_fast.yaml
model:
  occupancy_base: 7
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
  out_dir: runs/fast_base
  init_from: runs/fast/last.pt
  lr: 5.0e-05
  iterations: 4000
