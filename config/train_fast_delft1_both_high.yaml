# Stage 5 arm N: arm M (config/train_fast_delft1_both.yaml) with the simulated high mount's
# short buffers shielded: its single frames (data/sim5/train_high@1) listed twice, and its
# 3-frame buffers (data/sim5/train_high@3) added. M was inside the rule on every screened
# row but lost 4.4 % CD on val_high with 1 frame and 3.4 % with 3 on the card. Same rule as
# F-M (docs/tuning/cosine_continuation_2026-12-23.md), written before the run: every issue
# 23 bar the default meets still met, every row within 2 % of the default on CD and UCD (the
# low mount at the default's density, benchmarks/equal_density.py; the high mount and Astyx
# at the default's operating point), VoD CD better.
#   radar-diffusion train --config config/train_fast_delft1_both_high.yaml [--resume]
extends: train_fast_delft1_both.yaml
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
  - data/sim5/train_high@1
  - data/sim5/train_high@3
  - data/sim5/train_low@3
  out_dir: runs/fast_delft1_both_high
