#!/usr/bin/env bash
# The main job: build the default procedural dataset (once), evaluate the baselines (Scan-RL's shipped
# policy among them) and the shipped GenNBV policy on its two unseen test splits (committed: the README's
# tables are generated from them): `test` (house families) at T = 30 views into RESULTS, `test_objects`
# (object categories) at the paper's T = 20 for objects into RESULTS/objects; write the coverage plots and
# print the tables. A rerun reuses the dataset (complete scenes are skipped) and every report whose inputs
# (code, dataset content, config, policy) are unchanged; delete OUT (its keys) to recompute everything.
# The same run under another evaluation config and policy writes another table, e.g. the paper's teleport
# rule with the box policy:
#   NBV_EVAL_CONFIG=configs/eval_teleport_cpu.yaml NBV_RESULTS=results/teleport NBV_OUT=out/teleport \
#   NBV_POLICY=nbvtai/policies/pretrained/gennbv_box_cpu.safetensors NBV_LEARNED_BASELINES= scripts/demo.sh
set -euo pipefail
cd "$(dirname "$0")/.."
NBV=".venv/bin/nbv"
DATA="${NBV_DATA:-data/default}"
OUT="${NBV_OUT:-out/demo}"
RESULTS="${NBV_RESULTS:-results}"
CONFIG="${NBV_EVAL_CONFIG:-configs/eval_cpu.yaml}"
POLICY="${NBV_POLICY:-nbvtai/policies/pretrained/gennbv_cpu.safetensors}"
# Learned baselines evaluated beside the policy (Scan-RL flies the path rule: empty for the teleport table).
LEARNED_BASELINES="${NBV_LEARNED_BASELINES-nbvtai/policies/pretrained/scan_rl_cpu.safetensors}"
WORKERS="$(nproc 2>/dev/null || echo 2)"

mkdir -p "$OUT" "$RESULTS"
preview=()
[ -f "$OUT/dataset_preview.png" ] || preview=(--preview "$OUT/dataset_preview.png")
$NBV preprocess --recipe datasets/default.yaml --out "$DATA" --workers "$WORKERS" "${preview[@]}"

code_hash="$(find pyproject.toml nbvtai -name "*.py" -o -name pyproject.toml | sort | xargs cat | sha256sum | cut -c1-16)"
data_hash="$(.venv/bin/python -c 'import sys; from nbvtai.data import Dataset; print(Dataset(sys.argv[1]).content_sha256())' "$DATA")"
inputs_hash() {  # code, dataset content, eval config, arguments and any file among them (a checkpoint)
    {
        echo "$code_hash"; echo "$data_hash"; cat "$CONFIG"; echo "$@"
        for arg in "$@"; do if [ -f "$arg" ]; then sha256sum "$arg"; fi; done
    } | sha256sum | cut -c1-16
}
evaluate() {  # evaluate DIR SPLIT VIEWS NAME ARGS...: one report, skipped when its inputs are unchanged
    local dir="$1" split="$2" views="$3" name="$4"; shift 4
    local key; key="$(inputs_hash "$split" "$views" "$@")"
    local keyfile="$OUT/$split.$name.key"
    mkdir -p "$dir"
    if [ -f "$dir/$name.json" ] && [ "$(cat "$keyfile" 2>/dev/null)" = "$key" ]; then
        echo "$name on $split: report up to date ($dir/$name.json)"
    else
        $NBV eval "$@" --dataset "$DATA" --split "$split" --views "$views" --config "$CONFIG" --num-envs 25 \
            --out "$dir/$name.json"
        echo "$key" > "$keyfile"
    fi
    reports+=("$dir/$name.json")
}
evaluate_split() {  # evaluate_split DIR SPLIT VIEWS: every baseline and the shipped policy, plot, table
    local dir="$1" split="$2" views="$3"
    reports=()
    for policy in random random-hemisphere uniform-hemisphere greedy-ig oracle-greedy oracle-beam; do
        evaluate "$dir" "$split" "$views" "$policy" --policy "$policy"
    done
    for learned in "$POLICY" $LEARNED_BASELINES; do
        if [ -f "$learned" ]; then
            evaluate "$dir" "$split" "$views" "$(basename "$learned" .safetensors)" --checkpoint "$learned"
        fi
    done
    $NBV plot-coverage "${reports[@]}" --out "$OUT/coverage_$split.png"
    echo "$split reports: $dir/; coverage plot: $OUT/coverage_$split.png"
    $NBV table "${reports[@]}"
}

evaluate_split "$RESULTS" test 30
evaluate_split "$RESULTS/objects" test_objects 20
echo "dataset preview: $OUT/dataset_preview.png"
