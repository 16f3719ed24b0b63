#!/usr/bin/env bash
# appl exp1 --agent llm end to end against the scripted local endpoint
# (scripts/llm_mock_server.py), then the same run replayed offline from its transcripts:
# the replay must send no request and rebuild identical artifacts, and the API key must
# appear in no file of either run.  The replay shares the live run's training cache: the
# feedback quotes measured latencies, which a retraining would measure anew.  A tiny recipe and one state per cell keep it short.
#   APPL=build/apps/appl/appl tests/llm/exp1_llm.sh WORKDIR
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
work="$1"
rm -rf "$work" && mkdir -p "$work"
key="sk-appl-test-$RANDOM$RANDOM-secret"
printf '%s\n' "$key" > "$work/key"

python3 "$root/scripts/llm_mock_server.py" "$here/drawer-open-n2.script.json" --port 0 \
  --port-file "$work/port" --log "$work/requests" 2> "$work/mock.log" &
mock=$!
trap 'kill $mock 2>/dev/null || true' EXIT
for _ in $(seq 100); do [[ -s "$work/port" ]] && break; sleep 0.1; done
[[ -s "$work/port" ]] || { echo "the mock server did not start"; cat "$work/mock.log"; exit 1; }
port="$(cat "$work/port")"

tiny=(--set updates=10 --set batch_size=8 --set "network.down_dims=[16,32]" --set network.step_embed_dim=16
      --set checkpoint_every=10 --set sampling_steps=4 --dev-per-cell 1 --test-per-cell 1 --threads 1
      --resamples 200 --quiet --priors "$root/priors")
"$APPL" exp1 --tasks drawer-open --n 2 "${tiny[@]}" --demos "$work/no-demos" --out "$work/live" \
  --agent llm --llm-model mock-model --llm-base-url "http://127.0.0.1:$port/v1" --llm-key-file "$work/key" \
  --llm-max-retries 2 > "$work/live.txt"
sent="$(ls "$work/requests" | wc -l)"
echo "live run: $sent requests to the mock endpoint"
# 9 replies and the scripted 429 once; the session is complete before the script's last entry.
[[ "$sent" -eq 10 ]] || { echo "expected 10 requests (9 replies, one 429 retried), got $sent"; exit 1; }

"$APPL" exp1 --tasks drawer-open --n 2 "${tiny[@]}" --demos "$work/live/demos" --out "$work/replay" \
  --replay "$work/live" --cache "$work/live/cache" > "$work/replay.txt"
[[ "$(ls "$work/requests" | wc -l)" -eq "$sent" ]] || { echo "the replay sent requests"; exit 1; }

python3 - "$work" <<'PY'
import json, pathlib, sys
work = pathlib.Path(sys.argv[1])
a, b = work / "live", work / "replay"
ca = json.loads((a / "drawer-open/n2/condition.json").read_text())
cb = json.loads((b / "drawer-open/n2/condition.json").read_text())
assert ca["designer"] == cb["designer"] == "llm:mock-model", (ca["designer"], cb["designer"])
assert ca["systems"] == cb["systems"], (ca["systems"], cb["systems"])
for mid, m in ca["models"].items():
    n = cb["models"][mid]
    for k in ("valid", "program_sha256", "dev", "test", "parameters"):
        assert m.get(k) == n.get(k), (mid, k)
assert ca["systems"]["q3"] is not None and ca["systems"]["q4"] is not None
sa, sb = a / "drawer-open/n2/session", b / "drawer-open/n2/session"
files = ["session.json"] + sorted(str(p.relative_to(sa)) for p in (sa / "candidates").rglob("*.json"))
assert len(files) > 4, files
for rel in files:
    assert (sa / rel).read_bytes() == (sb / rel).read_bytes(), rel
print("replay: condition and session artifacts identical;",
      "q3 =", ca["systems"]["q3"], "q4 =", ca["systems"]["q4"])
PY

key_hits="$(grep -rlF -- "$key" "$work/live" "$work/replay" "$work/live.txt" "$work/replay.txt" || true)"
[[ -z "$key_hits" ]] || { echo "the API key was written to: $key_hits"; exit 1; }
echo "ok: the key appears in no output file"
