# Arm S: stage 5 told which buffer frames saw each pixel. Two new input channels made from
# the frame each radar point came from (core/attributes.py): ``hits``, how many of the buffer's
# frames have a detection in a pixel's 3 x 3 neighbourhood, and ``recency``, how old its
# newest point is. Why: stage 5 fits its training streets no better than fresh ones
# (docs/tuning/radar_floor_2026-12-23.md), so it is short of capacity or of information, and
# the 5-frame BEV throws away which frame each detection came from, which says a lot:
# on data/sim5/val_low a radar pixel hit by all five frames lies within 0.25 m of the LiDAR
# 98 % of the time, one hit by a single frame 36 %, and within one bin of local radar density
# the hits still separate 0.56 from 0.98 (benchmarks/buffer_hits_probe.py).
# Recipe: exactly arm P's (config/train_fast_stage6_streets.yaml: stage 5's checkpoint and
# data plus data/sim5/train2_low, 2,000 iterations, cosine from 3e-5, seed 6), so arm P is its
# control and any difference is the two channels (they start with zero weights: the network
# starts out as stage 5).
# Rule, written before the run: exported with stage 5's inference section
# (--inference-from models/radar_diffusion_astyx_fast.ts), read by arm P's rule: pooled over
# data/sim5/val_low, check_low and check3_low (benchmarks/clip_pooled.py), each model at its
# own best 5-frame threshold (the lowest pooled CD whose pooled UCD is at least 40 % below raw
# radar's), S at least 2 % below stage 5 on CD; guards within 2 % (val_low with 1 frame at
# equal density, val_high with 5 frames, Astyx 300-399); VoD CD no worse; then
# data/sim5/check4_low decides, once; and the node benchmark keeps issue 22's p50 <= 77 ms,
# p99 <= 154 ms at 13 Hz.
#   radar-diffusion train --config config/train_fast_buffer.yaml [--resume]
extends: train_fast_stage6_streets.yaml
model:
  input_channels: [range, mount, history, hits, recency]
train:
  out_dir: runs/buffer_s
