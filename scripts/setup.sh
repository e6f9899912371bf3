#!/usr/bin/env bash
# Sets up nbvtai in a virtual environment inside the checkout (.venv), idempotently:
# a second run with an unchanged pyproject.toml returns in about a second.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON="${PYTHON:-python3}"
VENV=".venv"
STAMP="$VENV/.setup-stamp"

# Open3D loads libusb-1.0 at import time; fresh Debian machines lack it.
if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
    echo "setup: installing the system library libusb-1.0 (needed by Open3D)"
    if [ "$(id -u)" = "0" ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    $SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null
fi

if [ ! -x "$VENV/bin/python" ]; then
    echo "setup: creating $VENV"
    "$PYTHON" -m venv "$VENV"
fi

want="$(sha256sum pyproject.toml | cut -d' ' -f1)"
if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ]; then
    exit 0
fi

PIP="$VENV/bin/python -m pip"
$PIP install -q --upgrade pip 2>&1 | grep -v -i "warning: location" || true
# A torch that is already installed (a user's CUDA build, say) is kept. Otherwise take the CPU
# build pinned here: a loose requirement would pull a CUDA build of several GB.
if ! "$VENV/bin/python" -c "import torch" 2>/dev/null; then
    echo "setup: installing torch (CPU build ${NBVTAI_TORCH_VERSION:-2.13.0})"
    $PIP install -q "torch==${NBVTAI_TORCH_VERSION:-2.13.0}" 2>&1 | grep -v -i "warning: location" || true
fi
echo "setup: installing nbvtai and its dependencies"
$PIP install -q -e ".[dev]" 2>&1 | grep -v -i "warning: location" || true
"$VENV/bin/python" -c "import nbvtai, taichi, torch, open3d, stable_baselines3, pettingzoo" 2>/dev/null \
    || { echo "setup: the installed packages do not import; see the messages above" >&2; exit 1; }
echo "$want" > "$STAMP"
echo "setup: done"
