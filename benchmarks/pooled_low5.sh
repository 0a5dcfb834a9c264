#!/usr/bin/env bash
# A training candidate against the shipped default on the low-mount 5-frame sets, pooled
# over whole clips: the first test of the 5-frame rules in docs/tuning/.
#   benchmarks/pooled_low5.sh CHECKPOINT OUT
# SHIPPED: the model to compare with (default: the shipped default; stage 5, the last
# one-network default: git show 01d2f9a:models/radar_diffusion_astyx_fast.ts > FILE).
# Exports CHECKPOINT with the inference section of models/radar_diffusion_astyx_fast.ts, then
# evaluates both, with raw radar and the classical rows, on data/sim5/val_low, check_low and
# check3_low (5 frames; one occupancy threshold per row, 0.222-0.322, for both models), and
# pools them (benchmarks/clip_pooled.py, against the 5x5 dilation) into OUT/pooled.md.
set -euo pipefail
ckpt=$1
out=$2
shipped=${SHIPPED:-models/radar_diffusion_astyx_fast.ts}  # the default to compare with
mkdir -p "$out"
radar-diffusion export "$ckpt" "$out/candidate.ts" --inference-from "$shipped"
runs=()
for s in val_low check_low check3_low; do
    radar-diffusion evaluate --model "$shipped" "$out/candidate.ts" --dataset "data/sim5/$s" \
        --history 5 --occupancy-thresholds 0.222 0.242 0.262 0.282 0.302 0.322 --threads 2 \
        --figures 0 --out "$out/both_$s" > "$out/both_$s.log" 2>&1
    runs+=("$out/both_$s")
done
python benchmarks/clip_pooled.py "${runs[@]}" --against "dilation 5x5" > "$out/pooled.md"
cat "$out/pooled.md"
