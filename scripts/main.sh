#!/usr/bin/env bash
# The main job (for now): set up APPL, then for each single-skill task record its 20
# demonstrations, check that they replay bit-exactly and render a filmstrip of the first
# one; for each long-horizon (Panda) task record its 12 planner demonstrations and check
# that they replay bit-exactly and succeed when replayed through the shared IK; then train
# a plain diffusion policy (recipe quick) on 5 drawer-open demonstrations and evaluate it
# on the 50 development states; and compose drawer-exchange from planner sub-goal calls
# through the executor on its 8 motion-OOD cases (examples/calls/drawer-exchange.json),
# after segmenting its demonstrations into skills (the construction agent's first step),
# and building its skill library (per skill the plain policy B0 and the embedded designer's
# three priors, trained on its segments with recipe exp2-cpu, verified from the
# demonstrated entry states, frozen and catalogued), and running Exp. 2's methods (the
# embedded runtime composer, the fixed-order rule, the interface ablations) with the
# library's policies on every drawer-exchange case.
#   scripts/main.sh                         every task
#   scripts/main.sh drawer-open door-open   only these (the policy step needs drawer-open)
# Outputs: runs/demos/<task>.h5, runs/render/<task>/filmstrip.png (+ frames/),
#          runs/policies/drawer-open-quick-d5/ (a policy package), runs/exec/*.json (traces),
#          runs/library/drawer-exchange/{segmentation,events}.json,
#          runs/library/drawer-exchange-cpu/ (catalogue.json, policies/<skill>.{B0,A1,A2,A3}/),
#          runs/exp2/drawer-exchange-cpu/ (table.md; drawer-exchange/{results.json, table.md,
#          paired.md, cases.md, episodes/<method>/<case>.{json,transcript.jsonl}}).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
APPL="./${APPL_BUILD_DIR:-build}/apps/appl/appl"
mapfile -t SINGLE < <("$APPL" tasks --names)
mapfile -t LONG < <("$APPL" tasks --names --suite long-horizon)
if (($#)); then TASKS=("$@"); else TASKS=("${SINGLE[@]}" "${LONG[@]}"); fi
for task in "${TASKS[@]}"; do
  echo "== $task"
  if [[ " ${LONG[*]} " == *" $task "* ]]; then
    # The 12 planner demonstrations (about 10 s per task, a minute for pour-and-return).
    "$APPL" demos --task "$task" --n 12 --out "runs/demos/$task.h5"
    "$APPL" replay --demos "runs/demos/$task.h5" --quiet | tail -n 1
    "$APPL" replay --demos "runs/demos/$task.h5" --through-ik --quiet | tail -n 1
  else
    "$APPL" demos --task "$task" --n 20 --out "runs/demos/$task.h5"
    "$APPL" replay --demos "runs/demos/$task.h5" --quiet | tail -n 1
    "$APPL" render --demos "runs/demos/$task.h5" --episode 0 --cameras front,corner \
      --frames 8 --out "runs/render/$task" --quiet
  fi
done
if [[ -f runs/demos/drawer-open.h5 ]]; then
  echo "== policy: quick recipe on 5 drawer-open demonstrations (about 2 minutes on 2 cores)"
  "$APPL" train --data runs/demos/drawer-open.h5 --demos 5 --recipe quick \
    --out runs/policies/drawer-open-quick-d5 --force
  "$APPL" rollout --policy runs/policies/drawer-open-quick-d5 --split dev --quiet
fi
if [[ " ${TASKS[*]} " == *" drawer-exchange "* ]]; then
  echo "== library: segment drawer-exchange's 12 demonstrations into skills (embedded backend)"
  "$APPL" library segment --task drawer-exchange --demos runs/demos/drawer-exchange.h5 \
    --out runs/library/drawer-exchange --quiet
  echo "== library: drawer-exchange's skill library (embedded backend, 12 policies, recipe exp2-cpu; about 8 hours on 2 cores, resumable)"
  "$APPL" library build --task drawer-exchange --demos runs/demos/drawer-exchange.h5 \
    --out runs/library/drawer-exchange-cpu
  "$APPL" library verify runs/library/drawer-exchange-cpu
  echo "== Exp. 2: every method (appl, no-hl and the interface ablations) on every drawer-exchange case with the library's policies"
  "$APPL" exp2 --library runs/library/drawer-exchange-cpu --out runs/exp2/drawer-exchange-cpu
  "$APPL" exp2 report runs/exp2/drawer-exchange-cpu
  echo "== executor: drawer-exchange composed from planner calls on its motion cases"
  mkdir -p runs/exec
  for k in 0 1 2 3 4 5 6 7; do
    "$APPL" exec --task drawer-exchange --case "motion/$k" --calls examples/calls/drawer-exchange.json \
      --out "runs/exec/drawer-exchange-motion-$k.json" | tail -n 1
  done
fi
echo "done: demonstrations in runs/demos/, filmstrips in runs/render/<task>/filmstrip.png,"
echo "      a policy in runs/policies/drawer-open-quick-d5, executor traces in runs/exec/,"
echo "      drawer-exchange's skills in runs/library/drawer-exchange/segmentation.json and its"
echo "      skill library in runs/library/drawer-exchange-cpu/ (appl library show DIR),"
echo "      Exp. 2 on it in runs/exp2/drawer-exchange-cpu/table.md"
