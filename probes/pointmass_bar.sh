#!/usr/bin/env bash
# The foundation issue's bar: pretrain + train + eval with default settings on each shipped
# PointMass distribution, timed. Writes results/pointmass_bar/<dist>/{metrics.json,trajectories.png}
# and results/pointmass_bar/summary.md. About 12 minutes per distribution on 2 CPU cores;
# DISTS=cardinal and DISTS=diagonal in two shells with OMP_NUM_THREADS=1 run two side by side.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl}
out=results/pointmass_bar
mkdir -p "$out"
if [ ! -f "$out/summary.md" ]; then
  echo "| distribution | modes reproduced | skill consistency | live skills | pretrain + train + eval (s) |" > "$out/summary.md"
  echo "|---|---|---|---|---|" >> "$out/summary.md"
fi
for dist in ${DISTS:-cardinal diagonal bifurcate}; do
  run=runs/bar_$dist
  rm -rf "$run"
  start=$(date +%s)
  .venv/bin/vgsd pretrain --prior bags/pointmass_$dist --out "$run" --quiet
  .venv/bin/vgsd train --run "$run" --quiet
  .venv/bin/vgsd eval --run "$run" --out "$out/$dist" > "$out/$dist.txt"
  secs=$(( $(date +%s) - start ))
  rm -rf "$out/$dist/rollouts"
  .venv/bin/python - "$out/$dist/metrics.json" "$dist" "$secs" >> "$out/summary.md" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
reached = sum(bool(v["skills"]) for v in m["modes"].values())
print(f"| {sys.argv[2]} | {reached}/{len(m['modes'])} | {m['consistency']:.2f} | {len(m['skills'])} | {sys.argv[3]} |")
PY
done
cat "$out/summary.md"
