"""What Python adds to a decision: the same decision on the same packet,
timed inside Rust (`contextflow.bench_rust_decide`, in this process) and
through the binding, side by side in one run. Prints medians of seven
batches, in nanoseconds per call.

    python python/bench/decide_bench.py [--iterations N]
"""

import argparse
import json
import pathlib
import statistics
import time

import contextflow as cf

REPO = pathlib.Path(__file__).resolve().parents[2]


def median_ns(f, iterations):
    per = max(1, iterations // 7)
    batches = []
    for _ in range(7):
        t = time.perf_counter_ns()
        for _ in range(per):
            f()
        batches.append((time.perf_counter_ns() - t) / per)
    return statistics.median(batches)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--iterations", type=int, default=140_000)
    a = p.parse_args()
    engine = cf.Project.load(REPO).engine()
    wf = engine.workflow(REPO / "tests" / "fixtures" / "decide" / "sink_c3_active.cf")
    text = (REPO / "contracts" / "examples" / "evidence" / "sink_search_in_view.json").read_text()
    packet = json.loads(text)
    read_once = engine.packet(packet)
    rust = cf.bench_rust_decide(engine, wf, text, a.iterations)
    rows = [
        ("decide, packet read once (Packet)", rust["decide_ns"],
         median_ns(lambda: engine.decide(wf, read_once, explain=False), a.iterations)),
        ("read + decide, packet as JSON text", rust["parse_and_decide_ns"],
         median_ns(lambda: engine.decide(wf, text, explain=False), a.iterations)),
        ("read + decide, packet as a dict", rust["parse_and_decide_ns"],
         median_ns(lambda: engine.decide(wf, packet, explain=False), a.iterations)),
    ]
    explained = median_ns(lambda: engine.decide(wf, read_once, explain=True), a.iterations)
    print(f"{'call':<38} {'Rust ns':>9} {'Python ns':>10} {'added ns':>9}")
    for name, r, py in rows:
        print(f"{name:<38} {r:>9.0f} {py:>10.0f} {py - r:>9.0f}")
    print(f"{'decide (Packet) with the explanation':<38} {'':>9} {explained:>10.0f}")


if __name__ == "__main__":
    main()
