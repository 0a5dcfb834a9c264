# Stage 5 arm E: the control arm (config/train_fast_cont.yaml: stage 4's recipe continued
# from the shipped weights) at 2.5x smaller steps, to see whether the VoD gain of the
# continuation keeps without its Astyx drift. Rule, written before the run: every validation
# set of benchmarks/candidate_eval.sh within 2 % of the default on CD and UCD, VoD CD better.
#   radar-diffusion train --config config/train_fast_cont_lr.yaml [--resume]
# What it did: docs/tuning/single_frame_low_mount_2026-12-22.md ("The control arm").
extends: train_fast_cont.yaml
train:
  out_dir: runs/fast_cont_lr
  lr: 2.0e-5
