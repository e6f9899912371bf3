#!/usr/bin/env bash
# The GPU path in one script: are the accelerator's results the CPU's, and how fast is it?
#
#   benchmarks/gpu.sh                        # NBVTAI_ARCH=cuda (the default): the real run
#   NBVTAI_ARCH=cpu benchmarks/gpu.sh        # the same steps on the CPU at smaller sizes (a few minutes)
#
# 1. Correctness: one process per arch (Taichi initialises once per process) renders a ring of views of
#    a procedural house for 4 envs, integrates them into occupancy grids and coverage, and writes the
#    arrays to an .npz; benchmarks/gpu_check.py compare prints the largest errors and the mismatch counts
#    of depth, hit kind, triangle ids, log-odds, occupancy states and coverage, and the script stops with
#    exit code 1 when one exceeds its tolerance (see Tolerances in benchmarks/gpu_check.py).
# 2. Speed, each figure beside its target: ray casting at 256 x 128^2 views (target >= 1 G rays/s, with
#    Open3D's Embree on the host's CPU beside it), env-steps/s at 256 envs x 400^2 depth with the paper's
#    settings (target >= 5,000; GenNBV reports about 380 end to end on a V100), and the peak GPU memory of
#    that env process (target < 4 GB; GenNBV needs about 20 GB).
#
# Peak GPU memory: Taichi has no query for it and the project's torch is the CPU build (no
# torch.cuda), so a background `nvidia-smi --query-gpu=memory.used -lms 100` samples the device's used
# memory while the env process runs; the peak is the largest sample less the sample taken before the
# process started. It counts all the process holds on the device: the CUDA context, Taichi's memory
# pool and every field. It needs nothing beyond the driver's nvidia-smi; without one it is skipped.
#
# Expected time on one H100: about 4 minutes (Taichi compiles the kernels for CUDA on a fresh machine,
# about a minute over the steps; building the 18 procedural scenes of the env step takes about
# 30 s on 16 cores; the rest is seconds). It must stay under 8 minutes there.
# Nothing is downloaded: it needs the repository and its .venv (or PYTHON=/path/to/python).
#
# Settings (environment variables; the CPU defaults in brackets):
#   NBVTAI_ARCH            cuda | vulkan | cpu (default cuda)
#   PYTHON                 interpreter (default .venv/bin/python of the checkout)
#   NBVTAI_GPU_OUT         folder for the results files (default: a new temporary folder)
#   NBVTAI_GPU_SIDE        depth side of the correctness views (160)
#   NBVTAI_GPU_RAY_VIEWS   views of the ray-casting figure (256) [16]
#   NBVTAI_GPU_ENVS        envs of the env-steps figure (256) [16]
#   NBVTAI_GPU_DEPTH       depth side of the env-steps figure (400) [128]
#   NBVTAI_GPU_STEPS       timed batched steps (20) [5]
#   NBVTAI_GPU_DATASET     a dataset folder for the env steps (default: build 18 procedural scenes)
set -euo pipefail

cd "$(dirname "$0")/.."
ARCH="${NBVTAI_ARCH:-cuda}"
PYTHON="${PYTHON:-.venv/bin/python}"
OUT="${NBVTAI_GPU_OUT:-$(mktemp -d -t nbv-gpu-XXXXXX)}"
mkdir -p "$OUT"
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
if [ "$ARCH" = cpu ]; then small=1; else small=0; fi
SIDE="${NBVTAI_GPU_SIDE:-160}"
RAY_VIEWS="${NBVTAI_GPU_RAY_VIEWS:-$([ $small = 1 ] && echo 16 || echo 256)}"
ENVS="${NBVTAI_GPU_ENVS:-$([ $small = 1 ] && echo 16 || echo 256)}"
DEPTH="${NBVTAI_GPU_DEPTH:-$([ $small = 1 ] && echo 128 || echo 400)}"
STEPS="${NBVTAI_GPU_STEPS:-$([ $small = 1 ] && echo 5 || echo 20)}"
check() { "$PYTHON" benchmarks/gpu_check.py "$@"; }
started=$SECONDS

echo "== nbvtai GPU check on $ARCH ($(date -u +%H:%M:%S) UTC); results in $OUT"
if command -v nvidia-smi >/dev/null; then
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true
fi
"$PYTHON" -c "import taichi, torch; print('taichi', taichi.__version__, '| torch', torch.__version__)" 2>/dev/null

echo "== 1. results on $ARCH against the CPU's (depth, occupancy, coverage)"
check results --arch cpu --out "$OUT/reference_cpu.npz" --side "$SIDE"
check results --arch "$ARCH" --out "$OUT/run_$ARCH.npz" --side "$SIDE"
if ! check compare "$OUT/reference_cpu.npz" "$OUT/run_$ARCH.npz"; then
    echo "FAILED: the $ARCH results differ from the CPU's beyond the tolerances" >&2
    exit 1
fi

echo "== 2. ray casting ($RAY_VIEWS x 128^2)"
check raycast --arch "$ARCH" --cameras "$RAY_VIEWS" --side 128

echo "== 3. env steps ($ENVS envs x ${DEPTH}^2) and peak GPU memory"
sampler=""
if [ "$ARCH" = cuda ] && command -v nvidia-smi >/dev/null; then
    before=$(nvidia-smi --query-gpu=memory.used --format=csv,noheader,nounits -i 0)
    nvidia-smi --query-gpu=memory.used --format=csv,noheader,nounits -i 0 -lms 100 > "$OUT/memory_mib.txt" &
    sampler=$!
fi
env_args=(env --arch "$ARCH" --envs "$ENVS" --depth "$DEPTH" --steps "$STEPS")
if [ -n "${NBVTAI_GPU_DATASET:-}" ]; then env_args+=(--dataset "$NBVTAI_GPU_DATASET"); fi
status=0
check "${env_args[@]}" || status=$?
if [ -n "$sampler" ]; then
    sleep 0.3
    kill "$sampler" 2>/dev/null || true
    wait "$sampler" 2>/dev/null || true
    peak=$(sort -n "$OUT/memory_mib.txt" | tail -1)
    used=$((peak - before))
    # 4 GB = 4e9 bytes = 3814 MiB (nvidia-smi counts MiB).
    verdict=$([ "$used" -lt 3815 ] && echo met || echo "NOT met")
    gb=$(awk -v m="$used" 'BEGIN { printf "%.2f", m * 1048576 / 1e9 }')
    echo "  peak GPU memory of the env process: $gb GB ($used MiB; $peak MiB used at the peak, $before before)" \
         "  target < 4 GB  $verdict   (GenNBV: about 20 GB)"
else
    echo "  peak GPU memory: not measured (needs NBVTAI_ARCH=cuda and nvidia-smi)"
fi
if [ "$status" -ne 0 ]; then
    echo "FAILED: the env-steps run exited with $status" >&2
    exit "$status"
fi
echo "== done in $((SECONDS - started)) s"
