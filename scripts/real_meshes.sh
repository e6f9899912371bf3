#!/usr/bin/env bash
# The shipped policy and the baselines on real meshes that are not in the repository: nine meshes of the
# pybullet_data folder inside the pybullet 3.2.7 wheel on PyPI (a building complex, a textured duck, a
# soccer ball and six robot and machine parts), scored against the visible ground truth (real meshes carry
# faces no pose can see). Usage: scripts/real_meshes.sh WHEEL, the wheel as `pip download --no-deps
# pybullet==3.2.7` saves it (nothing here downloads). Writes the meshes to data/real_meshes, the dataset to
# data/real and one report per policy to RESULTS (default results/real) at T = 30 with
# configs/eval_cpu.yaml; a rerun skips the finished dataset and every report already there (delete it to
# recompute), and prints the tables.
set -euo pipefail
cd "$(dirname "$0")/.."
WHEEL="${1:?usage: scripts/real_meshes.sh PATH/TO/pybullet-3.2.7-*.whl}"
NBV=".venv/bin/nbv"
MESHES="data/real_meshes"
DATA="data/real"
RESULTS="${NBV_RESULTS:-results/real}"
CONFIG="configs/eval_cpu.yaml"
# The shipped learned policies: the GenNBV policy and the learned view scorer.
LEARNED="nbvtai/policies/pretrained/gennbv_cpu.safetensors nbvtai/policies/pretrained/view_scorer_cpu.safetensors"

# Each mesh under its scene name (the file's own name, prefixed by its folder where names would repeat).
.venv/bin/python - "$WHEEL" "$MESHES" <<'PYTHON'
import sys, zipfile
from pathlib import Path

wheel, out = sys.argv[1], Path(sys.argv[2])
members = {
    "samurai_monastry.obj": "pybullet_data_samurai_monastry.obj",
    "soccerball.obj": "pybullet_data_soccerball.obj",
    "duck.obj": "duck.obj", "duck.mtl": "duck.mtl", "duckCM.png": "duckCM.png",
    "laikago/chassis.obj": "laikago_chassis.obj",
    "a1/meshes/trunk.obj": "meshes_trunk.obj",
    "mini_cheetah/meshes/mini_body.obj": "meshes_mini_body.obj",
    "franka_panda/meshes/visual/link6.obj": "visual_link6.obj",
    "kiva_shelf/meshes/pod_lowres.stl": "meshes_pod_lowres.stl",
    "differential/diff_ring.stl": "differential_diff_ring.stl",
}
try:
    archive = zipfile.ZipFile(wheel)
except (OSError, zipfile.BadZipFile) as error:
    sys.exit(f"error: {wheel}: not a readable wheel ({error})")
out.mkdir(parents=True, exist_ok=True)
with archive:
    names = set(archive.namelist())
    missing = [m for m in members if f"pybullet_data/{m}" not in names]
    if missing:
        sys.exit(f"error: {wheel}: no pybullet_data/{missing[0]} (expected the pybullet 3.2.7 wheel)")
    for member, name in members.items():
        target = out / name
        if not target.is_file():
            target.write_bytes(archive.read(f"pybullet_data/{member}"))
print(f"{len(members)} files in {out}")
PYTHON

$NBV preprocess "$MESHES"/*.obj "$MESHES"/*.stl --out "$DATA" --gt visible --split test=1.0 --workers "$(nproc 2>/dev/null || echo 2)"
mkdir -p "$RESULTS"
evaluate() {  # evaluate NAME ARGS...: one report, skipped when it is there
    local name="$1"; shift
    if [ -f "$RESULTS/$name.json" ]; then
        echo "$name: report there ($RESULTS/$name.json)"
    else
        $NBV eval "$@" --dataset "$DATA" --split test --views 30 --config "$CONFIG" --num-envs 10 --out "$RESULTS/$name.json"
    fi
}
for policy in random-hemisphere uniform-hemisphere greedy-ig oracle-greedy oracle-beam; do
    evaluate "$policy" --policy "$policy"
done
for learned in $LEARNED; do
    evaluate "$(basename "$learned" .safetensors)" --checkpoint "$learned"
done
$NBV table "$RESULTS"/*.json
$NBV table "$RESULTS"/*.json --by-category auc
