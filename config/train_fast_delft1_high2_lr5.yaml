# Stage 5 arm L: arm K (config/train_fast_delft1_high2.yaml: the Delft-like single frames,
# the simulated high-mount 5-frame clips weighted twice) at H's 5e-5 peak instead of J's 3e-5.
# K held val_high (+0.7 % CD, where J lost 2.2 %) but lost 2.4 % UCD on Astyx 300-399; H, at
# 5e-5, had gained 2.1 % UCD there. Between arms the Astyx means move by about 2 %, so this
# is one more draw more than a lever; it is run because the pair is cheap (one run).
# Same rule as F-K (docs/tuning/cosine_continuation_2026-12-23.md), written before the run:
# every issue 23 bar the default meets still met, every row within 2 % of the default on CD
# and UCD (the low mount at the default's density, benchmarks/equal_density.py; the high
# mount and Astyx at the default's operating point), VoD CD better.
#   radar-diffusion train --config config/train_fast_delft1_high2_lr5.yaml [--resume]
extends: train_fast_delft1_high2.yaml
train:
  out_dir: runs/fast_delft1_high2_lr5
  lr: 5.0e-5
