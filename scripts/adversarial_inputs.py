#!/usr/bin/env python3
"""Writes the adversarial-size inputs of scripts/adversarial.sh into a folder.

Each input is 10x to 100x past what is authored or recorded in normal use:
evidence packets full of unknown labels (what a recorder that writes raw
detector classes produces), a 10 MB packet, a 1,000,000-record trace, a
rule set of 10,000 rows, a 100-room scene and a 1 MB instruction.
"""
import json
import os
import sys

out = sys.argv[1]
trace_template = sys.argv[2] if len(sys.argv) > 2 else None
os.makedirs(out, exist_ok=True)


def write(name, text):
    with open(os.path.join(out, name), "w") as f:
        f.write(text)


# Packets with N unknown labels, compact, on one line (as recorders write them).
for n in (1_000, 5_000, 20_000, 200_000):
    anchors = ",".join(f'"raw_class_{k:06d}":{{"distance":1.5}}' for k in range(n))
    write(f"packet_unknown_{n}.json", '{"anchors":{' + anchors + '},"fitness":0.5}')

# A valid 10 MB packet: a long observation summary.
write("packet_valid_10mb.json", json.dumps({"observation": "x" * (10 << 20), "fitness": 0.5}))

# 10,000 rule rows over the default factors.
rows = []
for k in range(10_000):
    # 40 distinct thresholds: the compiler takes at most 64 distinct tests.
    fit = f"< {0.05 + (k % 40) / 50:.2f}"
    rows.append(
        f"  - id: row_{k:05d}\n"
        f"    when: {{ handoff_met: {'true' if k % 2 else 'false'}, executor_fitness: \"{fit}\" }}\n"
        f"    update: continue\n"
        f"    explain: \"row {k}\"\n"
    )
rules = open("rules/default.yaml").read()
head = rules[: rules.index("rows:")]
write("rules_10000.yaml", head + "rows:\n" + "".join(rows) + "  - id: otherwise\n    update: continue\n")

# A 100-room scene: a 10 x 10 grid of 4 m rooms, doors between neighbours.
kinds = ["bedroom", "kitchen", "bathroom", "office", "hallway", "living_room"]
lines = ["name: grid100", "rooms:"]
for i in range(10):
    for j in range(10):
        x, y = i * 4, j * 4
        lines.append(f"  - {{ id: r{i}_{j}, kind: {kinds[(i + j) % 6]}, rect: [{x}, {y}, {x + 4}, {y + 4}] }}")
lines.append("doors:")
for i in range(10):
    for j in range(10):
        if i < 9:
            lines.append(f"  - {{ kind: door, center: [{i * 4 + 4}, {j * 4 + 2}], width: 0.9, axis: y }}")
        if j < 9:
            lines.append(f"  - {{ kind: door, center: [{i * 4 + 2}, {j * 4 + 4}], width: 0.9, axis: x }}")
lines.append("objects:")
for i in range(10):
    for j in range(10):
        lines.append(f"  - {{ class: chair, position: [{i * 4 + 1}, {j * 4 + 1}] }}")
lines.append("start: { position: [1.0, 2.0], heading_deg: 0 }")
write("scene_100_rooms.yaml", "\n".join(lines) + "\n")

# A 1 MB instruction.
sentence = "Walk past the bed and leave the bedroom through the door, then turn left into the hallway. "
write("instruction_1mb.txt", sentence * ((1 << 20) // len(sentence) + 1))

# A 1,000,000-record trace: the header and a short record of a real trace,
# repeated. Since trace version 3 a record leaves out the fields that repeat
# the record before (the reader carries them forward): the records are made
# whole first, the shortest is written whole once, and its repeats leave out
# what it said, as the writer does for a robot standing still.
CARRIED = ("state", "packet", "memory", "context", "factors", "explanation")
if trace_template:
    with open(trace_template) as f:
        header = f.readline()
        records = [json.loads(line) for line in f if line.strip()]
    last = {}
    for r in records:
        for k in CARRIED:
            if k not in r and k in last:
                r[k] = last[k]
        last = r
    shortest = min(records, key=lambda r: len(json.dumps(r)))
    line = json.dumps(shortest, separators=(",", ":")) + "\n"
    if json.loads(header).get("version", 0) >= 3:
        repeat = {k: v for k, v in shortest.items() if k not in CARRIED}
        again = json.dumps(repeat, separators=(",", ":")) + "\n"
    else:
        again = line
    with open(os.path.join(out, "trace_1m.jsonl"), "w") as f:
        f.write(header)
        f.write(line)
        for i in range(100):
            f.write(again * (9_999 if i == 0 else 10_000))
