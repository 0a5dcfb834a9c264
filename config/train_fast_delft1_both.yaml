# Stage 5 arm M: arm K (config/train_fast_delft1_high2.yaml: 3e-5 cosine, the simulated
# high-mount 5-frame clips weighted twice) with the single frames of the street canyons
# (data/sim_vod/train@1) back beside the Delft-like single frames instead of replaced by
# them. Every arm that swapped them (H, J, K, L) lost 2.3-6.3 % UCD on val_low's single
# frames at the default's density: does keeping both kinds of street keep that coverage and
# the VoD gain? Same rule as F-L (docs/tuning/cosine_continuation_2026-12-23.md), written
# before the run: every issue 23 bar the default meets still met, every row within 2 % of
# the default on CD and UCD (the low mount at the default's density,
# benchmarks/equal_density.py; the high mount and Astyx at the default's operating point),
# VoD CD better.
#   radar-diffusion train --config config/train_fast_delft1_both.yaml [--resume]
extends: train_fast_delft1_high2.yaml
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
  - data/sim_vod/train@1
  - data/sim_delft/train_low@1
  - data/sim5/train_high@1
  - data/sim5/train_low@3
  out_dir: runs/fast_delft1_both
