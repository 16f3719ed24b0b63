#!/usr/bin/env bash
# The main job (for now): set up APPL, then for each task record its 20 demonstrations,
# check that they replay bit-exactly, and render a filmstrip of the first one.
#   scripts/main.sh                      all six tasks
#   scripts/main.sh drawer-open door-open   only these
# Outputs: runs/demos/<task>.h5, runs/render/<task>/filmstrip.png (+ frames/).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
APPL="./${APPL_BUILD_DIR:-build}/apps/appl/appl"
if (($#)); then TASKS=("$@"); else mapfile -t TASKS < <("$APPL" tasks --names); fi
for task in "${TASKS[@]}"; do
  echo "== $task"
  "$APPL" demos --task "$task" --n 20 --out "runs/demos/$task.h5"
  "$APPL" replay --demos "runs/demos/$task.h5" --quiet | tail -n 1
  "$APPL" render --demos "runs/demos/$task.h5" --episode 0 --cameras front,corner \
    --frames 8 --out "runs/render/$task" --quiet
done
echo "done: demonstrations in runs/demos/, filmstrips in runs/render/<task>/filmstrip.png"
