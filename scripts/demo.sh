#!/usr/bin/env bash
# The main job: build the default procedural dataset (once), evaluate the baselines (Scan-RL's shipped
# policy among them) and the shipped GenNBV policy on its two unseen test splits, `test` (house families)
# at T = 30 views and `test_objects` (object categories) at the paper's T = 20 for objects; write the
# coverage plots and print the tables. Two modes:
#   scripts/demo.sh (`make demo`): the reports go to OUT/results and OUT/results/objects (git-ignored) and
#     no tracked file changes. At the end each table is printed beside the committed record's (RESULTS and
#     RESULTS_OBJECTS) with the largest difference of a mean AUC or FCR in points and whether it lies within
#     the tolerance (nbvtai.reporting.compare.MEAN_TOLERANCE_POINTS, `nbv table ... --against`); the script
#     exits 1 when either table does not agree with the record.
#   scripts/demo.sh --record (`make record`): the reports are written into the record itself, RESULTS and
#     RESULTS_OBJECTS (the README's tables are generated from them); review with `git diff`, then commit.
# A rerun reuses the dataset (complete scenes are skipped) and every report that records the key of the
# evaluation it would make (`nbv eval --reuse`: the policy or checkpoint content, the dataset content, the
# config, the arguments and nbvtai's source); delete a report to recompute it.
# Settings, environment variables (default): NBV_DATA (data/default), NBV_RECIPE (datasets/default.yaml),
# NBV_OUT (out/demo), NBV_RESULTS (results), NBV_RESULTS_OBJECTS (RESULTS/objects), NBV_EVAL_CONFIG
# (configs/eval_cpu.yaml), NBV_POLICY (the shipped GenNBV policy), NBV_LEARNED_BASELINES (the shipped Scan-RL
# policy and learned view scorer; several separated by spaces), NBV_BASELINES (the six planners below, separated by spaces) and
# NBV_SCENES (only the first N scenes of each split: a quick check, which the record does not compare with).
# The same run under another evaluation config and policy makes another table, e.g. the paper's teleport
# rule with the box policy, compared with its record (add --record to rewrite that record):
#   NBV_EVAL_CONFIG=configs/eval_teleport_cpu.yaml NBV_RESULTS=results/teleport \
#   NBV_RESULTS_OBJECTS=results/objects_teleport NBV_OUT=out/teleport NBV_LEARNED_BASELINES= \
#   NBV_POLICY=nbvtai/policies/pretrained/gennbv_box_cpu.safetensors scripts/demo.sh
set -euo pipefail
cd "$(dirname "$0")/.."
RECORD_MODE=0
case "${1:-}" in
    "") ;;
    --record) RECORD_MODE=1 ;;
    *) echo "usage: scripts/demo.sh [--record]" >&2; exit 2 ;;
esac
NBV=".venv/bin/nbv"
DATA="${NBV_DATA:-data/default}"
RECIPE="${NBV_RECIPE:-datasets/default.yaml}"
OUT="${NBV_OUT:-out/demo}"
RESULTS="${NBV_RESULTS:-results}"
RESULTS_OBJECTS="${NBV_RESULTS_OBJECTS:-$RESULTS/objects}"
CONFIG="${NBV_EVAL_CONFIG:-configs/eval_cpu.yaml}"
POLICY="${NBV_POLICY:-nbvtai/policies/pretrained/gennbv_cpu.safetensors}"
# Learned policies evaluated beside it: Scan-RL and the learned view scorer (both fly the path rule: empty for
# the teleport table).
LEARNED_BASELINES="${NBV_LEARNED_BASELINES-nbvtai/policies/pretrained/scan_rl_cpu.safetensors nbvtai/policies/pretrained/view_scorer_cpu.safetensors}"
BASELINES="${NBV_BASELINES:-random random-hemisphere uniform-hemisphere greedy-ig oracle-greedy oracle-beam}"
scene_option=()
[ -z "${NBV_SCENES:-}" ] || scene_option=(--scenes "$NBV_SCENES")
WORKERS="$(nproc 2>/dev/null || echo 2)"
if [ "$RECORD_MODE" = 1 ]; then
    houses_dir="$RESULTS" objects_dir="$RESULTS_OBJECTS"
else
    houses_dir="$OUT/results" objects_dir="$OUT/results/objects"
fi

mkdir -p "$OUT"
preview=()
[ -f "$OUT/dataset_preview.png" ] || preview=(--preview "$OUT/dataset_preview.png")
$NBV preprocess --recipe "$RECIPE" --out "$DATA" --workers "$WORKERS" "${preview[@]}"

evaluate() {  # evaluate DIR SPLIT VIEWS NAME ARGS...: one report, kept when it records this evaluation's key
    local dir="$1" split="$2" views="$3" name="$4"; shift 4
    mkdir -p "$dir"
    # --reuse: a report made by the same evaluation (policy, dataset content, config, nbvtai source...) is kept.
    $NBV eval "$@" --dataset "$DATA" --split "$split" --views "$views" --config "$CONFIG" --num-envs 25 \
        --out "$dir/$name.json" --reuse
    reports+=("$dir/$name.json")
}
evaluate_split() {  # evaluate_split DIR SPLIT VIEWS: every baseline and the shipped policy, plot, table
    local dir="$1" split="$2" views="$3"
    reports=()
    for policy in $BASELINES; do
        evaluate "$dir" "$split" "$views" "$policy" --policy "$policy" "${scene_option[@]}"
    done
    for learned in "$POLICY" $LEARNED_BASELINES; do
        if [ -f "$learned" ]; then
            evaluate "$dir" "$split" "$views" "$(basename "$learned" .safetensors)" --checkpoint "$learned" \
                "${scene_option[@]}"
        fi
    done
    $NBV plot-coverage "${reports[@]}" --out "$OUT/coverage_$split.png"
    echo "$split reports: $dir/; coverage plot: $OUT/coverage_$split.png"
}

evaluate_split "$houses_dir" test 30
houses_reports=("${reports[@]}")
evaluate_split "$objects_dir" test_objects 20
objects_reports=("${reports[@]}")
echo "dataset preview: $OUT/dataset_preview.png"
if [ "$RECORD_MODE" = 1 ]; then
    echo; $NBV table "${houses_reports[@]}"
    echo; $NBV table "${objects_reports[@]}"
    echo; echo "the record is rewritten: review it with git diff $RESULTS $RESULTS_OBJECTS"
    exit 0
fi
# Each table beside the record's; one that does not agree fails the run, once both are printed.
status=0
echo; $NBV table "${houses_reports[@]}" --against "$RESULTS" || status=1
echo; $NBV table "${objects_reports[@]}" --against "$RESULTS_OBJECTS" || status=1
exit "$status"
