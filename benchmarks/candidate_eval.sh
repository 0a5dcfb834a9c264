#!/usr/bin/env bash
# A training candidate beside the shipped default, at the default's own operating point.
#   [SIM=data/rcs] [SCALES="0.7 0.8 0.9 1.0"] benchmarks/candidate_eval.sh CHECKPOINT OUT
# SHIPPED: the model to compare with (default: the shipped default; stage 5, the last
# one-network default: git show 01d2f9a:models/radar_diffusion_astyx_fast.ts > FILE).
# Exports CHECKPOINT with the whole inference section of models/radar_diffusion_astyx_fast.ts
# (export --inference-from: its thresholds, far-range keys, step ranking and confidence
# table). Then it evaluates both on the validation sets: simulated low mount at 1, 2 and 5
# frames, high mount at 5, 3 and 1, Astyx 300-399, and the three View-of-Delft frames as a guard.
# Needs SIM/val_low and SIM/val_high (SIM default data/sim5) and
# data/astyx/dataset_astyx_hires2019 (models/README.md says how to make them); the guard
# needs ../shared/data/vod_example_set. Writes OUT/<set>/summary.md and prints the means.
# With SCALES, the candidate's low-mount thresholds (1 and 5 frames) are swept by those
# factors too (OUT/sweep_low1, OUT/sweep_low5), and benchmarks/equal_density.py prints its
# CD / UCD at the default's point count there.
set -euo pipefail
ckpt=$1
out=$2
shipped=${SHIPPED:-models/radar_diffusion_astyx_fast.ts}  # the default to compare with
sim=${SIM:-data/sim5}
mkdir -p "$out"
cand="$out/candidate.ts"
radar-diffusion export "$ckpt" "$cand" --inference-from "$shipped"
run() {  # name, evaluate arguments
    local name=$1
    shift
    radar-diffusion evaluate "$@" --model "$shipped" "$cand" --no-classical --threads 2 \
        --figures 0 --out "$out/$name" > "$out/$name.log" 2>&1
    echo "== $name"
    grep "^| " "$out/$name/summary.md" | head -4 | cut -d'|' -f2,3,5,11
}
run low1 --dataset "$sim/val_low" --history 1 --every 4
run low2 --dataset "$sim/val_low" --history 2 --every 4
run low5 --dataset "$sim/val_low" --history 5 --every 2
run high5 --dataset "$sim/val_high" --history 5 --every 2
run high3 --dataset "$sim/val_high" --history 3 --every 4
run high1 --dataset "$sim/val_high" --history 1 --every 4
run astyx --dataset data/astyx/dataset_astyx_hires2019 --frames 300:400
if [ -d ../shared/data/vod_example_set ]; then
    run vod --dataset ../shared/data/vod_example_set --history 1
fi
if [ -n "${SCALES:-}" ]; then
    for h in 1 5; do
        every=$([ "$h" = 1 ] && echo 4 || echo 2)
        # shellcheck disable=SC2086  # SCALES is a list of numbers
        radar-diffusion evaluate --dataset "$sim/val_low" --history "$h" --every "$every" \
            --model "$cand" --no-classical --threshold-scales $SCALES --threads 2 \
            --figures 0 --out "$out/sweep_low$h" > "$out/sweep_low$h.log" 2>&1
        python benchmarks/equal_density.py "$out/sweep_low$h/summary.md" \
            "$out/low$h/summary.md" | tail -1
    done
fi
