#!/usr/bin/env bash
# Records demonstrations with the CLI and checks them with the robomimic-style reader.
# Also checks that the reader rejects a file that breaks the layout (the check can fail).
set -euo pipefail
out="$1"
mkdir -p "$out"
here="$(cd "$(dirname "$0")" && pwd)"
py=/usr/bin/python3
"$APPL" demos --task pick-place-wall --n 2 --out "$out/demos.h5" --quiet
"$py" "$here/check_robomimic_layout.py" "$out/demos.h5"
# A broken copy (demo_1 renamed to demo_7) must be reported.
"$py" - "$out/demos.h5" "$out/broken.h5" <<'PY'
import shutil, sys, h5py
shutil.copy(sys.argv[1], sys.argv[2])
with h5py.File(sys.argv[2], "a") as f:
    f.move("data/demo_1", "data/demo_7")
PY
if "$py" "$here/check_robomimic_layout.py" "$out/broken.h5"; then
  echo "the reader accepted a broken file" >&2
  exit 1
fi
echo "robomimic-layout check passed"
