#!/usr/bin/env python3
"""Step-by-step comparison of a rollout trace with the demonstration of the same layout.

`appl rollout --split demo --trace DIR` writes trace-demo_<cell>_<index>.csv: per control
step the observation the policy acted on, its action and the metrics (docs/formats.md,
"Rollout traces").  A demo-split layout is the starting state of the demonstration with
the same index, so row t of the trace and row t of that demonstration start alike.  This
prints, for every --every-th step, the policy's action next to the demonstrated one and
how far chosen observation fields have drifted from the demonstration's.

  scripts/trace_vs_demo.py runs/traces/trace-demo_LL_00.csv runs/demos/assembly.h5 \\
      --fields hand_pos,ring_pos,gripper_aperture --every 2

Needs h5py and numpy (pip install h5py numpy).
"""
import argparse
import csv
import math
import re
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("trace", help="trace-demo_<cell>_<index>.csv from appl rollout --trace")
    ap.add_argument("demos", help="the demonstration file the policy was trained on (appl demos)")
    ap.add_argument("--demo", type=int, default=None,
                    help="demonstration index (default: the index in the trace's file name)")
    ap.add_argument("--fields", default="", help="comma-separated observation fields to compare (default: all)")
    ap.add_argument("--every", type=int, default=1, help="print every N-th step")
    ap.add_argument("--first", type=int, default=0, help="first step to print")
    ap.add_argument("--last", type=int, default=-1, help="last step to print (default: the trace's end)")
    args = ap.parse_args()
    try:
        import h5py
        import numpy as np
    except ImportError:
        sys.exit("trace_vs_demo.py needs h5py and numpy: pip install h5py numpy")

    index = args.demo
    if index is None:
        m = re.search(r"_(\d+)\.csv$", args.trace)
        if not m:
            sys.exit(f"{args.trace}: no layout index in the name; give --demo N")
        index = int(m.group(1))
    with open(args.trace) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"{args.trace}: no rows")
    actions = [k for k in rows[0] if k.startswith("act_")]

    with h5py.File(args.demos, "r") as h:
        key = f"demo_{index}"
        if key not in h["data"]:
            sys.exit(f"{args.demos}: no {key} (the file has {len(h['data'])} demonstrations)")
        demo = h["data"][key]
        demo_actions = demo["actions"][:]
        obs = {name: demo["obs"][name][:] for name in demo["obs"]}
    fields = [f for f in args.fields.split(",") if f] or sorted(obs)
    for f in fields:
        if f not in obs:
            sys.exit(f"--fields: no observation field '{f}' (known: {', '.join(sorted(obs))})")

    def trace_field(row, name, dim):
        if dim == 1:
            return np.array([float(row[name])])
        return np.array([float(row[f"{name}_{k}"]) for k in range(dim)])

    n = len(demo_actions)
    last = len(rows) - 1 if args.last < 0 else min(args.last, len(rows) - 1)
    header = "step chunk | " + " ".join(f"{a[4:]:>6}" for a in actions) + " | demo " + \
             " ".join(f"{a[4:]:>6}" for a in actions) + " | " + " ".join(f"d({f})" for f in fields)
    print(f"{args.trace} against {key} of {args.demos} ({n} steps); d(field): distance to the demonstration's value")
    print(header)
    for t in range(args.first, last + 1, args.every):
        r = rows[t]
        act = " ".join(f"{float(r[a]):+6.2f}" for a in actions)
        dem = " ".join(f"{v:+6.2f}" for v in demo_actions[t]) if t < n else " ".join("     -" for _ in actions)
        dist = []
        for f in fields:
            dim = obs[f].shape[1] if obs[f].ndim > 1 else 1
            if t >= n:
                dist.append("-")
                continue
            d = trace_field(r, f, dim) - np.asarray(obs[f][t]).reshape(-1)
            dist.append(f"{math.sqrt(float(np.dot(d, d))):.4f}")
        print(f"{int(r['step']):4d} {'*' if r['new_chunk'] == '1' else ' '}     | {act} | demo {dem} | " + " ".join(dist))


if __name__ == "__main__":
    main()
