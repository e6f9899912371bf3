#!/usr/bin/env bash
# The main job: build the default procedural dataset (once), evaluate the baselines and the shipped
# GenNBV policy on its unseen test split at T = 30 views, print the table and write the coverage plot.
# A rerun reuses the dataset (complete scenes are skipped) and rewrites the reports.
set -euo pipefail
cd "$(dirname "$0")/.."
NBV=".venv/bin/nbv"
DATA="${NBV_DATA:-data/default}"
OUT="${NBV_OUT:-out/demo}"
CONFIG="${NBV_EVAL_CONFIG:-configs/eval_cpu.yaml}"
POLICY="nbvtai/policies/pretrained/gennbv_cpu.zip"
WORKERS="$(nproc 2>/dev/null || echo 2)"

mkdir -p "$OUT"
preview=()
[ -f "$OUT/dataset_preview.png" ] || preview=(--preview "$OUT/dataset_preview.png")
$NBV preprocess --recipe datasets/default.yaml --out "$DATA" --workers "$WORKERS" "${preview[@]}"
reports=()
for policy in random random-hemisphere uniform-hemisphere greedy-ig oracle-greedy; do
    $NBV eval --policy "$policy" --dataset "$DATA" --split test --views 30 --config "$CONFIG" --num-envs 25 \
        --out "$OUT/$policy.json"
    reports+=("$OUT/$policy.json")
done
if [ -f "$POLICY" ]; then
    $NBV eval --checkpoint "$POLICY" --dataset "$DATA" --split test --views 30 --config "$CONFIG" --num-envs 25 \
        --out "$OUT/gennbv.json"
    reports+=("$OUT/gennbv.json")
fi
$NBV plot-coverage "${reports[@]}" --out "$OUT/coverage.png"
echo "reports, coverage plot and dataset preview: $OUT/"
