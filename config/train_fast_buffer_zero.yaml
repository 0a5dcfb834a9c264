# Arm S3: arm S2 (config/train_fast_buffer_lr.yaml) with buffer channels that are 0 for a
# single snapshot: ``repeats`` (frames beyond the first with a detection in a pixel's 3 x 3
# neighbourhood) and ``staleness`` (the age of its newest point), core/attributes.py.
# Why: S2 passed the pooled 5-frame rule (2.3 % below stage 5, 11.0 % below the 5x5
# dilation) but lost single frames at the low mount (val_low 1 frame +7.2 % UCD at equal
# density, VoD CD worse). With one frame its ``hits`` and ``recency`` hold exactly the values
# that mark a likely ghost in a full buffer; these two are 0 there, so a snapshot reaches the
# new stem weights as zeros and the network as stage 5 saw it
# (docs/tuning/buffer_hits_2026-12-24.md).
# Rule, written before the run: S2's (pooled over val_low, check_low and check3_low at each
# model's own best 5-frame threshold, at least 2 % below stage 5 on CD; the guards of
# benchmarks/candidate_eval.sh with SCALES within 2 %: val_low 1 frame at equal density,
# val_high 5 frames, Astyx 300-399; VoD CD no worse); then data/sim5/check4_low once, by the
# criterion written in the note for S2; then the node benchmark (p50 <= 77 ms, p99 <= 154 ms
# at 13 Hz).
#   radar-diffusion train --config config/train_fast_buffer_zero.yaml [--resume]
extends: train_fast_buffer_lr.yaml
model:
  input_channels: [range, mount, history, repeats, staleness]
train:
  out_dir: runs/buffer_s3
