# Stage 5 arm J: arm H (config/train_fast_delft1_cos.yaml) at a 3e-5 peak instead of 5e-5.
# H lost 2.4 % CD on the simulated high mount with 5 frames and G, the schedule alone, 1.3 %:
# does a smaller step keep that set within the rule and the low mount's gain? Same rule as
# F-I (docs/tuning/cosine_continuation_2026-12-23.md), written before the run.
#   radar-diffusion train --config config/train_fast_delft1_cos_lr.yaml [--resume]
extends: train_fast_delft1_cos.yaml
train:
  out_dir: runs/fast_delft1_cos_lr
  lr: 3.0e-5
