#!/usr/bin/env bash
# The prior-program preset: for each example program in priors/examples/ (or the programs
# named), run the interface check on its task's demonstrations, train it with the quick
# recipe on 5 demonstrations and evaluate it on the 50 development states.  About 3 minutes
# per program on 2 cores.  Needs the demonstrations of scripts/main.sh (runs/demos/).
#   scripts/priors.sh                                  every example program
#   scripts/priors.sh priors/drawer-open/B1.json ...   only these
# Outputs: runs/policies/priors/<program id>/ (policy packages), and per program the
#          interface check and the rollout report in runs/policies/priors/<id>.txt.
# A program already trained is only evaluated again; FORCE=1 retrains it.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
APPL="./${APPL_BUILD_DIR:-build}/apps/appl/appl"
if (($#)); then PROGRAMS=("$@"); else PROGRAMS=(priors/examples/*.json); fi
mkdir -p runs/policies/priors
for program in "${PROGRAMS[@]}"; do
  task=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["task"])' "$program")
  id=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["id"])' "$program")
  demos="runs/demos/$task.h5"
  [[ -f "$demos" ]] || "$APPL" demos --task "$task" --n 20 --out "$demos"
  echo "== $id ($task)"
  report="runs/policies/priors/$id.txt"
  {
    "$APPL" prior check "$program" --data "$demos" --demos 5 --quiet
    if [[ -f "runs/policies/priors/$id/manifest.json" && -z "${FORCE:-}" ]]; then
      echo "(already trained: runs/policies/priors/$id; FORCE=1 retrains)"
    else
      # An interrupted training run resumes from its checkpoint.
      "$APPL" train --data "$demos" --demos 5 --recipe quick --prior "$program" \
        --out "runs/policies/priors/$id" --quiet ${FORCE:+--force}
    fi
    "$APPL" rollout --policy "runs/policies/priors/$id" --split dev --quiet
  } | tee "$report.tmp"
  mv "$report.tmp" "$report"
done
