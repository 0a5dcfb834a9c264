# Arm R, a long run for the next sessions: the stage 5 network 12.5 % wider (model.nf 18:
# 3.36 GFLOP per 256 x 256 forward, counted by torch's FlopCounterMode, inside the CPU
# issue's 4; 2.55 M parameters against 2.05 M), trained from scratch in one run on stage 5's
# whole recipe (its losses, the _sharp teacher on the Astyx pairs, cosine schedule) and on
# the data of arm P (stage 5's plus data/sim5/train2_low). Why: stage 5 fits its own
# training streets no better than fresh ones and its loss has been flat for three stages
# (docs/tuning/radar_floor_2026-12-23.md): it is short of capacity or of information, and
# this run tests capacity. 16,000 iterations, checkpointed every 250 (--resume carries on
# after an interruption); about 0.35 s an iteration on two free AVX2 cores.
# Rule, written before the run: exported with stage 5's inference section, read by arm P's
# rule (pooled over val_low, check_low and check3_low at its own best 5-frame threshold by
# the 5-frame rule, at least 2 % below stage 5 on CD; the guards within 2 %; VoD CD no
# worse); then data/sim5/check4_low decides, once, and the node benchmark must keep issue
# 22's p50 <= 77 ms and p99 <= 154 ms at 13 Hz. If it falls short, the same recipe at
# nf 16 (the control this run lacks) tells width from the one-stage recipe.
#   radar-diffusion train --config config/train_fast_wide.yaml [--resume]
extends: train_fast_stage6_streets.yaml
model:
  nf: 18
train:
  init_from: null
  lr: 1.0e-4
  warmup: 500
  iterations: 16000
  seed: 11
  out_dir: runs/wide18
