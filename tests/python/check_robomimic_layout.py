#!/usr/bin/env python3
"""Reads an APPL demonstration file the way robomimic and diffusion_policy do and checks
every property their loaders rely on.  Usage: check_robomimic_layout.py FILE.h5

Exit status 0 when the file is readable as-is, 1 with one line per problem otherwise.
"""
import json
import sys

import h5py
import numpy as np


def check(path):
    problems = []
    # robomimic opens datasets with SWMR and the latest file format.
    with h5py.File(path, "r", swmr=True, libver="latest") as f:
        if "data" not in f:
            return ["no /data group"]
        data = f["data"]
        keys = list(data.keys())
        demos = sorted(keys, key=lambda k: int(k.split("_")[1]) if k.startswith("demo_") else -1)
        if any(not k.startswith("demo_") for k in keys):
            problems.append("/data holds groups other than demo_<i>: %s" % keys)
        expected = ["demo_%d" % i for i in range(len(keys))]
        if demos != expected:
            problems.append("demo groups are not contiguous from demo_0: %s" % demos)
        # env_args: robomimic's EnvUtils reads env_name, type and env_kwargs.
        try:
            env_args = json.loads(data.attrs["env_args"])
            for k in ("env_name", "type", "env_kwargs"):
                if k not in env_args:
                    problems.append("env_args lacks '%s'" % k)
            if not isinstance(env_args.get("env_kwargs"), dict):
                problems.append("env_args.env_kwargs is not a dict")
            if env_args.get("type") != 2:
                problems.append("env_args.type is %r, expected 2 (gym-like)" % env_args.get("type"))
        except (KeyError, ValueError) as e:
            problems.append("env_args missing or not JSON: %s" % e)
        schema = json.loads(data.attrs["schema"])
        total = 0
        for name in demos:
            g = data[name]
            n = g.attrs.get("num_samples")
            if n is None or np.ndim(n) != 0:
                problems.append("%s: num_samples missing or not scalar" % name)
                continue
            n = int(n)
            total += n
            actions = g["actions"][()].astype("float32")  # robomimic casts non-obs keys
            if actions.ndim != 2 or actions.shape[0] != n:
                problems.append("%s/actions has shape %s, expected (%d, A)" % (name, actions.shape, n))
            for key in ("rewards", "dones"):
                if g[key].shape != (n,):
                    problems.append("%s/%s has shape %s, expected (%d,)" % (name, key, g[key].shape, n))
            dones = g["dones"][()]
            if dones[-1] != 1 or dones[:-1].any():
                problems.append("%s/dones is not 1 exactly at the last step" % name)
            if g["states"].shape[0] != n or g["states"].ndim != 2:
                problems.append("%s/states has shape %s" % (name, g["states"].shape))
            for field in schema["fields"]:
                ds = g["obs"].get(field["name"])
                if ds is None:
                    problems.append("%s/obs/%s missing" % (name, field["name"]))
                elif ds.shape != (n, field["dim"]):
                    problems.append("%s/obs/%s has shape %s, expected (%d, %d)" %
                                    (name, field["name"], ds.shape, n, field["dim"]))
            if not np.isfinite(actions).all() or np.abs(actions).max() > 1.0:
                problems.append("%s/actions are not finite values in [-1, 1]" % name)
        if int(data.attrs["total"]) != total:
            problems.append("total = %s, but num_samples sum to %d" % (data.attrs["total"], total))
        if "mask" in f:
            for key, ds in f["mask"].items():
                if ds.dtype.kind != "S":
                    problems.append("mask/%s is not fixed-length bytes" % key)
                for d in ds[()]:
                    if d.decode() not in keys:
                        problems.append("mask/%s names %s, which does not exist" % (key, d))
    return problems


def main():
    if len(sys.argv) != 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    problems = check(sys.argv[1])
    for p in problems:
        print("problem: " + p)
    if not problems:
        print("ok: %s reads as a robomimic dataset" % sys.argv[1])
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
