#!/usr/bin/env bash
# The main job on the embedded default dataset, as far as the pipeline exists.
set -euo pipefail
cd "$(dirname "$0")/.."
NBV=".venv/bin/nbv"
$NBV info
