#!/usr/bin/env python3
"""Per executor, the share of its claims of success that were true: what an
executor's reliability prior is calibrated from (docs/belief.md, "Trust").

    scripts/reliability.py [--agent exec-driven] EPISODES.jsonl [...]

Reads the `support.claims` tallies a bench writes for the baselines (whose
executors run undisturbed) and the fault study's per-report truths, pooled
over every file given (a fault sweep's `rate-*/episodes.jsonl` together).
"""
import json
import sys
from collections import defaultdict


def main(argv):
    agent = "exec-driven"
    files = []
    it = iter(argv[1:])
    for a in it:
        if a == "--agent":
            agent = next(it)
        else:
            files.append(a)
    if not files:
        sys.exit(__doc__)
    judged = defaultdict(int)
    true = defaultdict(int)
    walks = defaultdict(int)
    true_walks = defaultdict(int)
    study = [0, 0]
    for path in files:
        with open(path) as f:
            for line in f:
                e = json.loads(line)
                if e.get("agent") != agent:
                    continue
                for name, t in e.get("support", {}).get("claims", {}).items():
                    judged[name] += t["judged"]
                    true[name] += t["true_claims"]
                    walks[name] += t.get("walks_judged", 0)
                    true_walks[name] += t.get("true_walks", 0)
                for r in (e.get("detection") or {}).get("reports", []):
                    if r["status"] == "succeeded":
                        study[0] += 1
                        study[1] += r["truth"] == "true"
    print(f"claims of {agent} in {len(files)} file(s)")
    for name in sorted(judged):
        n, k = judged[name], true[name]
        w, tw = walks[name], true_walks[name]
        print(
            f"  {name:<20} claims {k:>6} of {n:>6} true: {k / max(n, 1):.3f}"
            f"   walking steps {tw:>6} of {w:>6} true: {tw / max(w, 1):.3f}"
        )
    if study[0]:
        print(f"  {'followers (study)':<20} {study[1]:>6} of {study[0]:>6} claims true: {study[1] / study[0]:.3f}")


if __name__ == "__main__":
    main(sys.argv)
