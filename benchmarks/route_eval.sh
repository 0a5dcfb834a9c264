#!/usr/bin/env bash
# The router of docs/tuning/buffer_hits_2026-12-24.md ("route by buffer fill") on one set:
# exports FULL_CKPT as the full-buffer network (the shipped inference section, with the
# low-mount full-buffer threshold FULL_LOW_P, chosen on the pooled validation sets), routes
# the shipped default to it from a full buffer on (`radar-diffusion route`), and evaluates
# the routed model beside the shipped default and the classical rows, each model at its own
# operating point, pooled over the set's clips against the 5x5 dilation.
#   benchmarks/route_eval.sh FULL_CKPT SET OUT [HISTORY]
# e.g. benchmarks/route_eval.sh runs/buffer_s2/last.pt data/sim5/check4_low runs/router_check4
# BASE is the plain (unrouted) file to route from, default stage 5's:
#   git show 01d2f9a:models/radar_diffusion_astyx_fast.ts > runs/fast_stage5.ts
set -euo pipefail
full=$1
set=$2
out=$3
history=${4:-5}
low_p=${FULL_LOW_P:-0.242}
shipped=${BASE:-runs/fast_stage5.ts}
mkdir -p "$out"
radar-diffusion export "$full" "$out/full.ts" --inference-from "$shipped" \
    --occupancy-threshold-by-mount "0.47:0.09:0.262:$low_p" 1.55:0.035:0.088:0.1
radar-diffusion route "$shipped" "$out/full.ts" "$out/routed.ts"
radar-diffusion evaluate --model "$shipped" "$out/routed.ts" --dataset "$set" \
    --history "$history" --threads 2 --figures 0 --out "$out/eval" > "$out/eval.log" 2>&1
python benchmarks/clip_pooled.py "$out/eval" --against "dilation 5x5" > "$out/pooled.md"
cat "$out/pooled.md"
