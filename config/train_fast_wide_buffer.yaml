# Arm R2: arm R's wider network (model.nf 18, runs/wide18/last.pt) told which buffer frames saw
# each pixel, by S2's recipe (config/train_fast_buffer_lr.yaml: the hits and recency inputs,
# starting at zero weights, 3,000 iterations, cosine from 1e-4 with 200 warm-up, arm P's data).
# Why: arm R alone reached S2's pooled 5-frame CD without the buffer inputs
# (docs/tuning/radar_floor_2026-12-23.md, "Arm R, finished"), so width and the inputs may add.
# It is a candidate full-buffer network for the router (5 frames only; 1-4 frames keep the
# base network, so they cannot regress).
# Rule, written before the run: exported with stage 6's inference section, read by the
# router's rule (docs/tuning/buffer_hits_2026-12-24.md): pooled over val_low, check_low and
# check3_low at its own best 5-frame threshold (benchmarks/pooled_low5.sh), at least 2 %
# below S2 (0.398 at p 0.242) on CD; val_high with 5 frames within 2 % of S2; then
# data/sim5/check5_low (seed 4109, fresh) once, routed, below stage 6 on CD with UCD at
# least 40 % below raw; then the node benchmark keeps issue 22's p50 <= 77 ms and
# p99 <= 154 ms at 13 Hz.
#   radar-diffusion train --config config/train_fast_wide_buffer.yaml [--resume]
extends: train_fast_buffer_lr.yaml
model:
  nf: 18
train:
  init_from: runs/wide18/last.pt
  out_dir: runs/wide18_buffer
