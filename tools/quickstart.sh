#!/usr/bin/env bash
# Sets up Average Actions on a fresh machine (Python 3.11) and averages the sample takes:
# a virtual environment with the bpy module (Blender 5.0.1 embedded in Python), the system
# libraries Blender needs headless, then the batch command on sample_bvh/ into out/sample/.
set -euo pipefail
cd "$(dirname "$0")/.."
CACHE="${AVERAGE_ACTIONS_CACHE:-$HOME/.cache/average-actions}"
BPY_VERSIONS=5.0.1 tools/setup_env.sh system bpy
OUT="${1:-out/sample}"
"$CACHE/venv-bpy-5.0.1/bin/python" addon/cli.py sample_bvh/take_*.bvh -o "$OUT" --quiet
echo "Averaged sample_bvh/ into $OUT:" && ls "$OUT"
