#!/usr/bin/env bash
# The picture of docs/guide/viewer.md: nbv show --html of two baselines side by side on a small procedural
# house, screenshot in headless chromium. The real dataset is not needed: a three-house procedural dataset
# (20,000 GT points each) is built into out/viewer/, each policy is evaluated on its test house at 12 views
# with a 64 x 64 depth camera and 0.25 m coverage voxels, and the page is opened at view 6.
# Usage: scripts/viewer_picture.sh [PNG] (default docs/images/viewer.png); needs chromium on the PATH.
set -euo pipefail
cd "$(dirname "$0")/.."
PNG="${1:-docs/images/viewer.png}"
NBV=".venv/bin/nbv"
OUT="out/viewer"
mkdir -p "$OUT"
printf 'camera: {depth_width: 64, depth_height: 64, gray_size: 16}\ncoverage: {voxel_size_m: 0.25}\n' > "$OUT/eval.yaml"
"$NBV" preprocess --procedural houses --count 3 --points 20000 --sampler blue-noise --out "$OUT/data" --no-progress
for policy in uniform-hemisphere greedy-ig; do
  "$NBV" eval --policy "$policy" --dataset "$OUT/data" --views 12 --scenes 1 --config "$OUT/eval.yaml" \
    --out "$OUT/$policy.json"
done
SCENE=$(.venv/bin/python -c "
import sys
from nbvtai.reporting.reports import read_report
print(read_report(sys.argv[1])['episodes'][0]['scene'])" "$OUT/uniform-hemisphere.json")
"$NBV" show "$OUT/uniform-hemisphere.json" "$OUT/greedy-ig.json" --scene "$SCENE" --html "$OUT/viewer.html"
chromium --headless --no-sandbox --disable-gpu --enable-unsafe-swiftshader --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync --user-data-dir="$OUT/profile" \
  --virtual-time-budget=10000 --window-size=1400,760 --screenshot="$PNG" "file://$PWD/$OUT/viewer.html#view=6" \
  2>/dev/null
echo "wrote $PNG"
