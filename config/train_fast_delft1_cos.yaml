# Stage 5 arm H: arm G (config/train_fast_cont_cos.yaml: stage 4's recipe, cosine schedule),
# with one source swapped: the single View-of-Delft-like frames of street canyons
# (data/sim_vod/train@1) become single frames of Delft-like streets (data/sim_delft/train_low@1:
# parked bicycles, cyclists, open sides). Arm F swapped the 5-frame canyons too; it moved the
# VoD frames and the low mount's frontier, but drifted Astyx by 3.4 % CD where G, with the
# same schedule, kept it (+0.4 %). The VoD guard is one radar frame a sample; the node's
# 5-frame input keeps the canyons it was trained on. Same rule as F and G (written there).
#   radar-diffusion train --config config/train_fast_delft1_cos.yaml [--resume]
extends: train_fast_cont_cos.yaml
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
  - data/sim_delft/train_low@1
  - data/sim5/train_high@1
  - data/sim5/train_low@3
  out_dir: runs/fast_delft1_cos
