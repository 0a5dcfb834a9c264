#!/usr/bin/env bash
# Threshold-scale sweeps of a candidate base network (1-4 frames) on the card's short-buffer
# validation rows, beside the rows of the model it would replace.
#   [SCALES="0.9 1 1.1 1.25 1.4 1.6"] benchmarks/base_threshold_sweeps.sh CANDIDATE.ts OUT
# CANDIDATE: an export with the current default's inference section (candidate_eval.sh writes
# one). For each row (val_low and val_high, 1 and 3 frames, every 4th frame, as
# benchmarks/card_eval.sh reads them) it writes OUT/<row>/summary.md with one model row per
# scale, and prints them with the scale the rule picks (benchmarks/pick_scale.py: the lowest
# CD whose UCD is no higher than the default's). REF: the default's runs of the same rows
# (default docs/eval_fast9, the card's: REF/<row>.md).
set -euo pipefail
cand=$1
out=$2
scales=${SCALES:-0.9 1 1.1 1.25 1.4 1.6}
ref=${REF:-docs/eval_fast9}
mkdir -p "$out"
for row in val_low:1 val_low:3 val_high:1 val_high:3; do
    set_name=${row%:*}
    h=${row#*:}
    name=${set_name}_$h
    # shellcheck disable=SC2086  # scales is a list of numbers
    radar-diffusion evaluate --dataset "data/sim5/$set_name" --history "$h" --every 4 \
        --model "$cand" --no-classical --threshold-scales $scales --threads 2 --figures 0 \
        --out "$out/$name" > "$out/$name.log" 2>&1
    echo "== $name (reference: $ref/$name.md)"
    grep "^| model" "$ref/$name.md" | head -1 | cut -d'|' -f2,3,5,11
    # the means table only (the paired rows below it start the same way)
    grep "^| model" "$out/$name/summary.md" | grep " p x" | head -"$(wc -w <<< "$scales")" \
        | cut -d'|' -f2,3,5,11
    python benchmarks/pick_scale.py "$out/$name/summary.md" "$ref/$name.md" || true
done
