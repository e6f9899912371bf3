#!/usr/bin/env bash
# The placement robustness table (docs/studies/placement.md): the shipped policies and the baselines on the
# test houses (T = 30) with the building turned any way (configs/eval_yaw_cpu.yaml), and also moved by up to
# 2 m and 4 m in x and y (configs/eval_offset2_cpu.yaml, configs/eval_offset4_cpu.yaml). The placements are
# drawn from each evaluation batch's seed, so every policy meets the same ones. The column of the dataset's
# own placement is the houses table of `make demo` (results/*.json). Writes one report per policy into
# results/placement/yaw, results/placement/offset2 and results/placement/offset4; a rerun keeps every report
# that records the same evaluation (--reuse).
set -euo pipefail
cd "$(dirname "$0")/.."
NBV=".venv/bin/nbv"
DATA="${NBV_DATA:-data/default}"
RESULTS="${NBV_RESULTS:-results/placement}"
BASELINES="uniform-hemisphere greedy-ig oracle-beam"
LEARNED="nbvtai/policies/pretrained/gennbv_cpu.safetensors nbvtai/policies/pretrained/scan_rl_cpu.safetensors nbvtai/policies/pretrained/view_scorer_cpu.safetensors"

for config in configs/eval_yaw_cpu.yaml configs/eval_offset2_cpu.yaml configs/eval_offset4_cpu.yaml; do
    name="$(basename "$config" _cpu.yaml)" && name="${name#eval_}"
    mkdir -p "$RESULTS/$name"
    reports=()
    for policy in $BASELINES; do
        $NBV eval --policy "$policy" --dataset "$DATA" --split test --views 30 --config "$config" --num-envs 25 \
            --out "$RESULTS/$name/$policy.json" --reuse
        reports+=("$RESULTS/$name/$policy.json")
    done
    for learned in $LEARNED; do
        out="$RESULTS/$name/$(basename "$learned" .safetensors).json"
        $NBV eval --checkpoint "$learned" --dataset "$DATA" --split test --views 30 --config "$config" \
            --num-envs 25 --out "$out" --reuse
        reports+=("$out")
    done
    echo; echo "$name ($config):"; $NBV table "${reports[@]}"
done
