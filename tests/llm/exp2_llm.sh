#!/usr/bin/env bash
# The LLM runtime agent end to end: appl exp2 --methods appl-llm against the scripted local
# endpoint (scripts/llm_mock_server.py), then the same run replayed offline.
#
#  1. The embedded composer (method appl) runs the cases on the reference planner skills.
#  2. Its tool transcripts become the mock's script: one conversation per case, one tool
#     call per reply, led by a reply with no tool call, a call the executor refuses, one
#     against the tool's schema and one whose arguments are no JSON object, so the
#     agent's repair paths run too.
#  3. appl-llm runs live against the mock: every episode must end as the embedded
#     composer's did (goal, goal step, steps, the policies called), and the requests must
#     be exactly the script's.
#  4. appl-llm replayed from the live run's transcripts: no request is sent, and every
#     outcome is identical to the live one; appl compose replays one case the same way.
#   APPL=build/apps/appl/appl tests/llm/exp2_llm.sh WORKDIR [CASE...]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
work="$1"
shift
cases=("$@")
[[ ${#cases[@]} -gt 0 ]] || cases=(task/open-drawer task/lift-red task/resume-red-on-pad)
rm -rf "$work" && mkdir -p "$work"
seg="$root/docs/results/exp2/drawer-exchange/segmentation.json"
select=()
for c in "${cases[@]}"; do select+=(--case "$c"); done

"$APPL" exp2 --segmentation "$seg" "${select[@]}" --methods appl --quiet --out "$work/embedded" > "$work/embedded.txt"

python3 - "$work" "$APPL" "${cases[@]}" <<'PY'
import json, pathlib, subprocess, sys
work, appl, cases = pathlib.Path(sys.argv[1]), sys.argv[2], sys.argv[3:]
known = json.loads(subprocess.run([appl, "cases", "--task", "drawer-exchange", "--json"], capture_output=True,
                                  text=True, check=True).stdout)
described = {c["id"]: c["description"] for c in known}
episodes = work / "embedded/drawer-exchange/episodes/appl"
conversations = {}
for case in cases:
    stem = case.replace("/", "_")
    calls = [json.loads(line) for line in (episodes / f"{stem}.transcript.jsonl").read_text().splitlines() if line]
    replies = [{"content": "Let me look at the library first."},
               {"tool_calls": [{"name": "call_policy", "arguments": {"policy": "no_such_skill.A9", "duration": 50}}]},
               {"tool_calls": [{"name": "read_contract", "arguments": {"policy": 7}}]},
               {"tool_calls": [{"name": "observe", "arguments": "{observation: false"}]}]
    replies += [{"tool_calls": [{"name": e["tool"], "arguments": e["args"]}]} for e in calls]
    match = "Instruction: " + described[case] + "\n"
    if match in conversations:  # one conversation serves both: their calls must agree (notes may differ)
        acts = lambda rs: [r for r in rs if "tool_calls" not in r or r["tool_calls"][0]["name"] != "notebook"]
        assert acts(conversations[match]) == acts(replies), f"{case}: shares its instruction with another case but not its calls"
        continue
    conversations[match] = replies
matches = list(conversations)
script = {"conversations": [{"match": m, "replies": r} for m, r in conversations.items()],
          "cases": {c: matches.index("Instruction: " + described[c] + "\n") for c in cases}}  # for the checks below
(work / "script.json").write_text(json.dumps(script, indent=1))
print("script:", sum(len(r) for r in conversations.values()), "replies in", len(conversations), "conversations for",
      len(cases), "cases")
PY

python3 "$root/scripts/llm_mock_server.py" "$work/script.json" --port 0 --port-file "$work/port" \
  --log "$work/requests" 2> "$work/mock.log" &
mock=$!
trap 'kill $mock 2>/dev/null || true' EXIT
for _ in $(seq 100); do [[ -s "$work/port" ]] && break; sleep 0.1; done
[[ -s "$work/port" ]] || { echo "the mock server did not start"; cat "$work/mock.log"; exit 1; }
port="$(cat "$work/port")"

"$APPL" exp2 --segmentation "$seg" "${select[@]}" --methods appl-llm --llm-model mock-model \
  --llm-base-url "http://127.0.0.1:$port/v1" --llm-max-retries 0 --quiet --out "$work/live" > "$work/live.txt"
sent="$(ls "$work/requests" | wc -l)"
echo "live run: $sent requests to the mock endpoint"

"$APPL" exp2 --segmentation "$seg" "${select[@]}" --methods appl-llm --replay "$work/live" --quiet \
  --out "$work/replay" > "$work/replay.txt"
[[ "$(ls "$work/requests" | wc -l)" -eq "$sent" ]] || { echo "the exp2 replay sent requests"; exit 1; }
"$APPL" compose --segmentation "$seg" --case "${cases[0]}" --replay "$work/live/drawer-exchange/episodes/appl-llm" \
  --out "$work/compose" > "$work/compose.txt"
[[ "$(ls "$work/requests" | wc -l)" -eq "$sent" ]] || { echo "the compose replay sent requests"; exit 1; }

python3 - "$work" "$sent" "${cases[@]}" <<'PY'
import json, pathlib, sys
work, sent, cases = pathlib.Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3:]
script = json.loads((work / "script.json").read_text())
replies = sum(len(script["conversations"][k]["replies"]) for k in script["cases"].values())
assert sent == replies, f"{sent} requests for {replies} scripted replies"
ep = lambda run, method: work / run / "drawer-exchange/episodes" / method
same = ("goal_reached", "goal_step", "episode_steps", "calls", "called", "ran")
for case in cases:
    stem = case.replace("/", "_")
    emb = json.loads((ep("embedded", "appl") / f"{stem}.json").read_text())
    live = json.loads((ep("live", "appl-llm") / f"{stem}.json").read_text())
    rep = json.loads((ep("replay", "appl-llm") / f"{stem}.json").read_text())
    for k in same:
        assert live[k] == emb[k], (case, k, live[k], emb[k])
    agent = live["agent"]
    assert agent["stop_reason"] == "finish", (case, agent)
    assert agent["rejected"] == 1 and agent["refusals"] == 2, (case, agent)
    assert agent["replayed"] == 0 and rep["agent"]["replayed"] == agent["model_requests"], (case, rep["agent"])
    # Everything but how the requests were answered (HTTP attempts, replayed) is the live run's.
    for k in ("replayed", "attempts"):
        live["agent"].pop(k); rep["agent"].pop(k)
    assert live == rep, (case, live, rep)
    a = (ep("live", "appl-llm") / f"{stem}.transcript.jsonl").read_text()
    b = (ep("replay", "appl-llm") / f"{stem}.transcript.jsonl").read_text()
    assert a == b, f"{case}: the replayed tool transcript differs"
    header = json.loads((ep("live", "appl-llm") / f"{stem}.llm.jsonl").read_text().splitlines()[0])
    assert header["role"] == "runtime" and header["model"] == "mock-model", header
summary = json.loads((work / "compose/summary.json").read_text())
first = json.loads((ep("live", "appl-llm") / (cases[0].replace("/", "_") + ".json")).read_text())
assert summary["cases"][0]["goal_reached"] == first["goal_reached"], summary
assert summary["cases"][0]["calls"] == first["called"], summary
print("appl-llm live: the embedded composer's episodes; replay (exp2 and compose): identical outcomes;",
      sum(json.loads((ep("live", "appl-llm") / (c.replace("/", "_") + ".json")).read_text())["goal_reached"]
          for c in cases), "of", len(cases), "goals reached")
PY
