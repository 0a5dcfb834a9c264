# Arm U: arm S2 (hits and recency at lr 1e-4, 3,000 iterations) with the simulated
# single-frame pairs anchored to stage 5's own occupancy (train.anchor).
# Why (docs/tuning/buffer_hits_2026-12-24.md): S2 was 2.3 % below stage 5 pooled over the
# low-mount 5-frame sets and 11.0 % below the 5x5 dilation, but lost single frames
# (val_low, 1 frame, at equal density: +7.2 % UCD; VoD CD 0.512 against 0.504), and the
# control showed the lr of 1e-4 is what costs them. Arm T kept 3e-5 on the old weights and
# stepped only the new input weights faster: 1.4 %, too little. Here every weight learns at
# 1e-4 as in S2, and the sources where single frames are taught (the @1 sim sources) learn
# stage 5's occupancy instead of the LiDAR's, so what the 1e-4 fine-tune teaches the 5-frame
# buffer has no reason to move a single frame. Everything else is S2's.
# Rule, written before the run: arm S2's (config/train_fast_buffer_lr.yaml): pooled over
# data/sim5/val_low, check_low and check3_low (benchmarks/pooled_low5.sh), each model at its
# own best 5-frame threshold (the lowest pooled CD whose pooled UCD is at least 40 % below
# raw radar's), U at least 2 % below stage 5 on CD; guards within 2 %
# (benchmarks/candidate_eval.sh: val_low with 1 frame at equal density, val_high with 5
# frames, Astyx 300-399); VoD CD no worse; then data/sim5/check4_low decides, once; then the
# node benchmark (issue 22's p50 <= 77 ms, p99 <= 154 ms at 13 Hz).
#   radar-diffusion train --config config/train_fast_buffer_anchor.yaml [--resume]
extends: train_fast_buffer_lr.yaml
train:
  anchor: models/radar_diffusion_astyx_fast.ts
  anchor_data:
  - data/sim_vod/train@1
  - data/sim_delft/train_low@1
  - data/sim5/train_high@1
  out_dir: runs/buffer_u
