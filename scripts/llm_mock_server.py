#!/usr/bin/env python3
"""A scripted, local stand-in for an OpenAI-compatible Chat Completions endpoint.

It lets `appl design --agent llm` (and later `appl exp1 --agent llm`) run end to end
without a model: every POST to /v1/chat/completions is answered with the next entry of
a script, and every request body is saved for inspection.  It speaks only to
127.0.0.1 and never calls anything else.

The script is a JSON file holding a list.  Each entry is either
  {"tool_calls": [{"name": "read_bundle", "arguments": {...}}, ...]}   a tool-call reply,
  {"content": "text"}                                                   a text reply, or
  {"status": 429, "body": {...}}                                        an error reply.
Tool-call ids are "call_<entry>_<k>"; arguments are sent as JSON strings, as the real
services do.  An argument value "$rule_choice" is replaced by the frozen rule's choice
in the newest get_dev_feedback result of the request ("rule_selection.selected"), so a
script can record q3 and q4 without knowing the feedback in advance.  An entry may also carry "finish_reason".  When the script is exhausted,
the server answers 500.

A script may instead hold one list of replies per conversation, for agents that hold
many (the runtime agent has one per episode):
  {"conversations": [{"match": "Instruction: only open the drawer", "replies": [...]}, ...]}
A request belongs to the first conversation whose "match" text appears in its first user
message (the runtime agent's facts name the case's instruction); a request without any
assistant message starts that conversation over from its first reply.  A request that
matches no conversation, or one whose replies are used up, is answered with 500.

  scripts/llm_mock_server.py SCRIPT.json --port 8765 --log DIR
  appl design ... --agent llm --llm-model mock --llm-base-url http://127.0.0.1:8765/v1
"""
import argparse
import json
import os
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


def rule_choice(request):
    """The frozen rule's choice in the newest feedback result that the request carries."""
    for m in reversed(request.get("messages", [])):
        if m.get("role") != "tool":
            continue
        try:
            result = json.loads(m.get("content") or "")
        except ValueError:
            continue
        value = result.get("value") if isinstance(result, dict) else None
        if isinstance(value, dict) and "rule_selection" in value:
            return value["rule_selection"].get("selected")
    return None


def fill(args, request):
    if not isinstance(args, dict):  # sent as it is: a test of arguments that are no JSON object
        return args
    return {k: (rule_choice(request) if v == "$rule_choice" else v) for k, v in args.items()}


def completion(entry, index, request):
    if "tool_calls" in entry:
        calls = [{"id": f"call_{index}_{k}", "type": "function",
                  "function": {"name": c["name"], "arguments": json.dumps(fill(c.get("arguments", {}), request))}}
                 for k, c in enumerate(entry["tool_calls"])]
        message = {"role": "assistant", "content": None, "tool_calls": calls}
        finish = entry.get("finish_reason", "tool_calls")
    else:
        message = {"role": "assistant", "content": entry.get("content", "")}
        finish = entry.get("finish_reason", "stop")
    return {"id": f"chatcmpl-mock-{index}", "object": "chat.completion", "created": 0, "model": "mock",
            "choices": [{"index": 0, "message": message, "finish_reason": finish}],
            "usage": {"prompt_tokens": 0, "completion_tokens": 0, "total_tokens": 0}}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("script")
    ap.add_argument("--port", type=int, default=8765, help="0: any free port (see --port-file)")
    ap.add_argument("--port-file", default="", help="write the port served on to this file once listening")
    ap.add_argument("--log", default="", help="directory for request_<n>.json files")
    args = ap.parse_args()
    with open(args.script) as f:
        script = json.load(f)
    conversations = None
    if isinstance(script, dict):
        conversations = script.get("conversations")
        if not isinstance(conversations, list) or not all(
                isinstance(c, dict) and isinstance(c.get("match"), str) and isinstance(c.get("replies"), list)
                for c in conversations):
            sys.exit("script: expected {\"conversations\": [{\"match\": TEXT, \"replies\": [...]}, ...]}")
    elif not isinstance(script, list):
        sys.exit("script: expected a JSON list of replies, or {\"conversations\": [...]}")
    positions = {}  # conversation index -> its next reply
    if args.log:
        os.makedirs(args.log, exist_ok=True)
    state = {"next": 0}
    lock = threading.Lock()

    def conversation_reply(request):
        """The replies of the request's conversation and its position in them (lock held)."""
        messages = request.get("messages", []) if isinstance(request, dict) else []
        users = [m.get("content") or "" for m in messages if isinstance(m, dict) and m.get("role") == "user"]
        first = users[0] if users else ""
        for k, c in enumerate(conversations):
            if c["match"] in first:
                if not any(isinstance(m, dict) and m.get("role") == "assistant" for m in messages):
                    positions[k] = 0
                position = positions.get(k, 0)
                positions[k] = position + 1
                return c["replies"], position
        return None, 0

    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, fmt, *a):
            sys.stderr.write("mock: " + (fmt % a) + "\n")

        def do_POST(self):
            body = self.rfile.read(int(self.headers.get("Content-Length", "0")))
            try:
                request = json.loads(body)
            except ValueError:
                request = {}
            with lock:
                index = state["next"]
                state["next"] += 1
                replies, position = script, index
                if conversations is not None:
                    replies, position = conversation_reply(request)
            if args.log:
                with open(os.path.join(args.log, f"request_{index}.json"), "wb") as f:
                    f.write(body)
            if not self.path.endswith("/chat/completions"):
                status, payload = 404, {"error": {"message": "unknown path " + self.path}}
            elif replies is None:
                status, payload = 500, {"error": {"message": "the request matches no conversation of the script"}}
            elif position >= len(replies):
                status, payload = 500, {"error": {"message": "the mock script is exhausted"}}
            elif "status" in replies[position]:
                status, payload = replies[position]["status"], replies[position].get("body", {})
            else:
                status, payload = 200, completion(replies[position], index, request)
            data = json.dumps(payload).encode()
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

    server = ThreadingHTTPServer(("127.0.0.1", args.port), Handler)
    port = server.server_address[1]
    if args.port_file:
        tmp = args.port_file + ".tmp"
        with open(tmp, "w") as f:
            f.write(f"{port}\n")
        os.replace(tmp, args.port_file)  # readers never see a half-written number
    what = f"{len(conversations)} conversations" if conversations is not None else f"{len(script)} replies"
    sys.stderr.write(f"mock: serving {what} on http://127.0.0.1:{port}/v1\n")
    server.serve_forever()


if __name__ == "__main__":
    main()
