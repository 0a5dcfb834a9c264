# Arm R3: arm R (runs/wide18/last.pt, nf 18) fine-tuned with twice the rollout share
# (train.rollout 0.6: that share of each batch sees the sampler's own state after its first
# step), 2,000 iterations, cosine from 3e-5 after 200 warm-up (stage 5's continuation).
# Why: as the router's base R is better than stage 5 on every short-buffer row, but on
# Astyx 300-399 its 4- and 8-step outputs are worse than its 1 step (UCD +5.6 % and +12.8 %;
# no step decode cures it: docs/tuning/wide_base_2026-12-24.md), so it has not learnt the
# later reverse steps as well as stage 5 did.
# Rule, written before the run: exported with runs/stage7/base.ts's inference section
# (export --inference-from), on Astyx 300-399 its 2- and 4-step CD and UCD each within 2 %
# of its 1 step, and its 1 step within 2 % of R's (0.858 / 0.360); then the second rule's
# rows of that note (the card's short-buffer rows and the VoD guard against stage 6), then
# data/sim5/check5_low at 1, 2 and 5 frames, once.
#   radar-diffusion train --config config/train_fast_wide_rollout.yaml [--resume]
extends: train_fast_wide.yaml
train:
  init_from: runs/wide18/last.pt
  rollout: 0.6
  lr: 3.0e-5
  warmup: 200
  iterations: 2000
  seed: 12
  out_dir: runs/wide18_rollout
