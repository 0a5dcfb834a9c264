# Arm T: arm S3's channels at arm S's lr, with a faster lr on their weights only.
# Why (docs/tuning/buffer_hits_2026-12-24.md): arm S (hits, recency at 3e-5) left the new
# stem weights near zero (|w| 0.005), since Lion moves each weight by at most lr per step;
# arms S2 and S3 (1e-4 for every weight) used the channels and beat the 5x5 dilation pooled
# by 11 %, but lost single frames, and the control (1e-4 without channels) showed that the
# higher lr on the old weights, not the channels, is what costs them. Here the old weights
# keep arm P's 3e-5 (whose single frames held), and the stem columns of the new channels
# step 10x faster (train.added_channel_lr_scale: 3e-4). The channels are repeats and
# staleness, which are 0 for a single snapshot: with one frame the new weights see zeros,
# so single frames differ from arm P only by the old weights' drift.
# Recipe otherwise arm S's = arm P's (stage 5's checkpoint and data plus
# data/sim5/train2_low, 2,000 iterations, cosine from 3e-5, seed 6).
# Rule, written before the run (arm S2's): exported with stage 5's inference section,
# pooled over data/sim5/val_low, check_low and check3_low (benchmarks/pooled_low5.sh), each
# model at its own best 5-frame threshold (the lowest pooled CD whose pooled UCD is at least
# 40 % below raw radar's), T at least 2 % below stage 5 on CD; guards within 2 %
# (benchmarks/candidate_eval.sh: val_low with 1 frame at equal density, val_high with 5
# frames, Astyx 300-399); VoD CD no worse; then data/sim5/check4_low decides, once (the
# candidate's CD below stage 5's at each one's own point, UCD at least 40 % below raw); and
# the node benchmark keeps issue 22's p50 <= 77 ms, p99 <= 154 ms at 13 Hz.
#   radar-diffusion train --config config/train_fast_buffer_split.yaml [--resume]
extends: train_fast_buffer.yaml
model:
  input_channels: [range, mount, history, repeats, staleness]
train:
  added_channel_lr_scale: 10.0
  out_dir: runs/buffer_t
