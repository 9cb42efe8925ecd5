#!/usr/bin/env bash
# The performance report, printed and written to benchmarks/latest.json.
set -euo pipefail
cd "$(dirname "$0")/.."
MUJOCO_GL=${MUJOCO_GL:-egl} .venv/bin/vgsd bench --out benchmarks/latest.json
