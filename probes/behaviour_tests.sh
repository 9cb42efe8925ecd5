#!/usr/bin/env bash
# The defaults on priors beyond Table 1: `vgsd pretrain` + `vgsd train` + `vgsd eval` with
# config/pointmass.yaml for each BAG:SEED given, two side by side with one torch thread each.
# Writes results/behaviour/<bag name>_s<seed>/{metrics.json,trajectories.png,eval.txt} and a row
# per run in results/behaviour/summary.md. About 4–5 minutes a pair on this 2-core machine.
#
#   bash probes/behaviour_tests.sh bags/pointmass_stops:0 bags/pointmass_outback:0 ...
#   SET=demo_bc=0.02 bash probes/behaviour_tests.sh ...   # one setting beside the defaults (runs named <bag>_s<seed>_<setting>)
#   .venv/bin/python probes/unseen_priors.py runs/unseen   # then runs/unseen/three_stops:0 ...
#   OUT=DIR RUNS=DIR SETTINGS="pretrain_steps=20 train_steps=100" EPISODES=1 bash probes/behaviour_tests.sh ...
#     # elsewhere, with settings over the defaults for every run and EPISODES rollouts a skill (the smoke test's)
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=1
out=${OUT:-results/behaviour}
runs=${RUNS:-runs/behaviour}
mkdir -p "$out"
one() {
  local bag=${1%:*} seed=${1##*:}
  local name
  name=$(basename "$bag")_s$seed${SET:+_${SET%%=*}}
  local run=$runs/$name start kv
  local settings=()
  for kv in ${SETTINGS:-}; do settings+=(--set "$kv"); done
  rm -rf "$run" "$out/$name"
  mkdir -p "$out/$name"
  start=$(date +%s)
  .venv/bin/vgsd pretrain --prior "$bag" --out "$run" --set seed="$seed" ${SET:+--set "$SET"} ${SETTINGS:+"${settings[@]}"} --quiet > /dev/null
  .venv/bin/vgsd train --run "$run" --quiet > /dev/null
  .venv/bin/vgsd eval --run "$run" --out "$out/$name" ${EPISODES:+--episodes-per-skill "$EPISODES"} --quiet > "$out/$name/eval.txt" 2>&1 || true
  rm -rf "$out/$name/rollouts"
  .venv/bin/python - "$out/$name/metrics.json" "$name" "$(( $(date +%s) - start ))" "$(git describe --always --dirty)" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
reached = sum(bool(v["skills"]) for v in m["modes"].values())
print(f"| {sys.argv[2]} | {reached}/{len(m['modes'])} | {m['coverage']:.2f} | {m['consistency']:.2f} | {len(m['skills'])} | {sys.argv[3]} | {sys.argv[4]} |")
PY
}
export -f one
export out runs SET SETTINGS EPISODES
if [ ! -f "$out/summary.md" ]; then
  echo "| prior, seed | modes reproduced | coverage | consistency | live skills | pretrain + train + eval (s) | commit |" > "$out/summary.md"
  echo "|---|---|---|---|---|---|---|" >> "$out/summary.md"
fi
printf '%s\n' "$@" | xargs -P 2 -I{} bash -c 'one "$@"' _ {} | tee -a "$out/summary.md"
