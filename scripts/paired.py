#!/usr/bin/env python3
"""Paired difference of two benchmark runs on the same episodes.

    scripts/paired.py A/episodes.jsonl B/episodes.jsonl [AGENT_A [AGENT_B]]

Matches runs on (split, set, episode) and prints, per split, the mean SR and
SPL of A and B and the mean per-episode difference B - A with its 95%
half-width (1.96 x the standard error of the paired mean). Every agent of a
benchmark runs every episode, so pairing removes the episodes' own spread:
use it to compare two rule files or two builds on one set of seeds, or two
agents of one run (pass the same file twice and name both agents).
Defaults: both agents `contextflow`. R2R outputs (`bench --env r2r`, no sets)
pair on (split, episode).
"""
import json
import math
import sys


def load(path, agent):
    runs = {}
    with open(path) as f:
        for line in f:
            r = json.loads(line)
            if r["agent"] == agent:
                runs[(r["split"], r.get("set"), r["episode"])] = r["metrics"]
    return runs


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    agent_a = argv[3] if len(argv) > 3 else "contextflow"
    agent_b = argv[4] if len(argv) > 4 else agent_a
    a, b = load(argv[1], agent_a), load(argv[2], agent_b)
    shared = sorted(k for k in a if k in b)
    if not shared:
        sys.exit(f"no episode of {agent_a} in {argv[1]} is also run by {agent_b} in {argv[2]}")
    for split in sorted({k[0] for k in shared}):
        keys = [k for k in shared if k[0] == split]
        n = len(keys)
        for metric in ("success", "spl"):
            xa = [float(a[k][metric]) for k in keys]
            xb = [float(b[k][metric]) for k in keys]
            d = [y - x for x, y in zip(xa, xb)]
            mean = sum(d) / n
            sd = math.sqrt(sum((x - mean) ** 2 for x in d) / (n - 1)) if n > 1 else 0.0
            half = 1.96 * sd / math.sqrt(n)
            print(
                f"{split:8s} {metric:8s} {agent_a} {100 * sum(xa) / n:5.1f}  "
                f"{agent_b} {100 * sum(xb) / n:5.1f}  B-A {100 * mean:+5.1f} ± {100 * half:4.1f} "
                f"(95%, n={n})"
            )


if __name__ == "__main__":
    main(sys.argv)
