# Stage 5 arm K: arm J (config/train_fast_delft1_cos_lr.yaml: the Delft-like single frames, a
# cosine schedule at a 3e-5 peak) with the simulated high-mount 5-frame clips
# (data/sim5/train_high) listed twice, so they get twice the weight. J kept Astyx level and
# moved the low mount, but lost 2.2 % CD on val_high with 5 frames, the one row outside the
# rule; every continuation so far lost 1.3-2.4 % there. Does a doubled share of that input
# hold it? Same rule as F-J (docs/tuning/cosine_continuation_2026-12-23.md), written before
# the run: every issue 23 bar the default meets still met, every row within 2 % of the
# default on CD and UCD (the low mount at the default's density), VoD CD better.
#   radar-diffusion train --config config/train_fast_delft1_high2.yaml [--resume]
extends: train_fast_delft1_cos_lr.yaml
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
  - data/sim5/train_high
  - data/sim_delft/train_low@1
  - data/sim5/train_high@1
  - data/sim5/train_low@3
  out_dir: runs/fast_delft1_high2
