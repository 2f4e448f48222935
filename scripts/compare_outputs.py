#!/usr/bin/env python3
"""Compares two output folders of scripts/outputs.sh: every file byte for
byte, except decision traces, which are compared record by record as JSON
with the trace version set aside (and trace v1's fields mapped onto v2's:
`update_text` dropped, the repair's `kept`, the reassignment as an object;
trace v3's records made whole: a field v3 leaves out is the record
before's; v3 writes no `rows_tried`, which its reader words from the
header's `rows` and the factors, tested against `explain` in
tests/runtime.rs, so they are compared only where both traces have them;
v4's header `digest` and a record's `rules`, which name the rule set that
decided, are set aside: a digest says nothing a v3 trace can be compared
on), and the HTML reports, which embed paths.

    scripts/compare_outputs.py OLD NEW
"""
import filecmp, json, os, sys

def v1_to_v2(r):
    r = dict(r); r.pop('update_text', None); r['v'] = None
    pd = dict(r.get('plan_diff') or {})
    if isinstance(pd.get('reassigned'), list):
        s, f, t = pd['reassigned']; pd['reassigned'] = {'stage': s, 'from': f, 'to': t}
    r['plan_diff'] = pd
    return r

def v2(r):
    r = dict(r); r['v'] = None
    u = dict(r['update']); u.pop('kept', None); r['update'] = u
    return r

# The fields a v3 record leaves out when they repeat the record before.
CARRIED = ('state', 'packet', 'memory', 'context', 'factors', 'explanation')

def whole(records):
    last = {}
    for r in records:
        if r.get('v', 0) >= 3:
            for k in CARRIED:
                if k not in r:
                    r[k] = last[k]
        last = r
    return records

def cmp_trace(a, b):
    la, lb = open(a).read().splitlines(), open(b).read().splitlines()
    if len(la) != len(lb):
        return f'{len(la)} lines against {len(lb)}'
    ha, hb = json.loads(la[0]), json.loads(lb[0])
    ha['version'] = hb['version'] = None
    for h in (ha, hb):
        h.pop('rows', None); h.pop('digest', None)
    if ha != hb:
        return 'header'
    ra, rb = whole([json.loads(x) for x in la[1:]]), whole([json.loads(y) for y in lb[1:]])
    for i, (rx, ry) in enumerate(zip(ra, rb)):
        rx = v1_to_v2(rx) if rx.get('v') == 1 else v2(rx)
        ry = v1_to_v2(ry) if ry.get('v') == 1 else v2(ry)
        rx.pop('rules', None); ry.pop('rules', None)
        if 'rows_tried' not in rx or 'rows_tried' not in ry:
            rx.pop('rows_tried', None); ry.pop('rows_tried', None)
        if rx != ry:
            return f'record {i + 1}: ' + ', '.join(k for k in rx if rx.get(k) != ry.get(k))
    return None

def main(old, new):
    bad = traces = 0
    for root, _, files in os.walk(old):
        for f in files:
            a = os.path.join(root, f); rel = os.path.relpath(a, old); b = os.path.join(new, rel)
            if rel.startswith(('report', 'run3.stdout')):
                continue  # they name the output folder
            if not os.path.exists(b):
                print('missing', rel); bad += 1
            elif f.endswith('.jsonl') and ('traces' in rel or rel.startswith(('demo', 'follow_', 'run3'))):
                traces += 1
                e = cmp_trace(a, b)
                if e:
                    print('trace', rel, e); bad += 1
            elif not filecmp.cmp(a, b, shallow=False):
                print('differs', rel); bad += 1
    print(f'{traces} traces compared; {bad} difference(s)')
    return 1 if bad else 0

if __name__ == '__main__':
    sys.exit(main(sys.argv[1], sys.argv[2]))
