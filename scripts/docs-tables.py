#!/usr/bin/env python3
"""The result tables in the docs are generated, not pasted: each sits between

    <!-- generated: ID -->
    ...
    <!-- /generated -->

and ID names a command below and the part of its output that goes there.
This script runs the commands (the release binary, built first) and checks
every region against them, or rewrites them.

    scripts/docs-tables.py            # check the fast regions (about 1.5 min)
    scripts/docs-tables.py --all      # also the 12,600-run fresh sets and the
                                      # R2R fault study (~9 min)
    scripts/docs-tables.py --write    # rewrite the regions it checked

Exit status 1 when a region differs (with a diff), 2 on a usage error or a
region whose ID is unknown. CI runs the fast check (.ci/run).
"""
import difflib, os, re, subprocess, sys, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, 'target', 'release', 'contextflow')
DOCS = ['README.md'] + sorted(
    os.path.join('docs', f) for f in os.listdir(os.path.join(ROOT, 'docs')) if f.endswith('.md'))

# A command's output is run once and shared by every region cut from it:
# (arguments, slow: only with --all, writes files: takes --out). The R2R
# commands read the public data from ../shared/data (never copied here).
R2R = ['--env', 'r2r', '--data', '../shared/data', '--split', 'val_seen', '--traces', 'none', '-q']
COMMANDS = {
    'main': (['bench', '-q', '--traces', 'none'], False, True),
    'fresh': (['bench', '-q', '--generate', '300', '--seed', '101,102,103', '--agents', 'all',
               '--traces', 'none', '--headline', '0'], True, True),
    'r2r': (['bench'] + R2R + ['--agents', 'all,reference'], False, True),
    'align': (['align', '--data', '../shared/data', '--split', 'val_seen'], False, False),
    'faults': (['bench'] + R2R + ['--fault-rate', 'sweep'], True, True),
}


def table_after(heading):
    """The Markdown table that follows the line `heading` (up to a blank line)."""
    def cut(text):
        lines = text.split('\n')
        if heading not in lines:
            raise KeyError(f'no line `{heading}` in the output')
        i = lines.index(heading) + 1
        while i < len(lines) and not lines[i].startswith('|'):
            i += 1
        j = i
        while j < len(lines) and lines[j].startswith('|'):
            j += 1
        return '\n'.join(lines[i:j]) + '\n'
    return cut


REGIONS = {
    'headline': ('main', table_after('## Headline: 300 generated episodes per split (seed 101), paired')),
    'shipped-native': ('main', table_after('### native split, shipped (30 episodes)')),
    'shipped-stress': ('main', table_after('### stress split, shipped (30 episodes)')),
    'fresh-native': ('fresh', table_after('### native split, mean ± sd over 3 sets (900 episodes per agent)')),
    'fresh-stress': ('fresh', table_after('### stress split, mean ± sd over 3 sets (900 episodes per agent)')),
    'r2r-val_seen': ('r2r', table_after(
        '### R2R val_seen (1021 instructions, 340 paths, 56 buildings; STOP within 3 m required, 40-step budget)')),
    'r2r-length': ('r2r', table_after('#### SR by instruction length')),
    'r2r-subinstructions': ('r2r', table_after('#### SR by FGR2R sub-instruction count')),
    'r2r-courses': ('r2r', table_after('#### Where runs go wrong (share of instructions)')),
    'align-fgr2r': ('align', table_after('#### Against FGR2R sub-instruction boundaries (chunk_view)')),
    'align-lar2r': ('align', table_after('#### Against LAR2R (last viewpoint tied to a stage\'s words)')),
    'align-lar2r-next': ('align', table_after("#### Against LAR2R where the next stage's words begin (FGR2R's convention)")),
    'align-grounding': ('align', table_after("#### What perception reports of the stages' targets along the reference path")),
    'faults-sr': ('faults', table_after('#### SR by fault rate')),
    'faults-spl': ('faults', table_after('#### SPL by fault rate')),
    'faults-ndtw': ('faults', table_after('#### nDTW by fault rate')),
    'faults-lead': ('faults', table_after("#### The layer's SR lead, paired (± standard error)")),
    'faults-by-fault': ('faults', table_after('#### SR at 30% by the faults a run met (runs)')),
}

MARK = re.compile(r'<!-- generated: ([\w-]+) -->\n(.*?)<!-- /generated -->', re.S)


def run(name, out_dir):
    args, _, writes = COMMANDS[name]
    if writes:
        args = args + ['--out', os.path.join(out_dir, name)]
    print(f'== contextflow {" ".join(args)}', file=sys.stderr)
    r = subprocess.run([BIN] + args, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f'contextflow {" ".join(args)} failed:\n{r.stderr}')
    return r.stdout


def main():
    want_all = '--all' in sys.argv
    write = '--write' in sys.argv
    unknown = [a for a in sys.argv[1:] if a not in ('--all', '--write')]
    if unknown:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    # A no-op when the binary is up to date; never check against a stale one.
    subprocess.run(['cargo', 'build', '--release', '--locked', '-q', '-p', 'contextflow-cli'],
                   cwd=ROOT, check=True)
    found = []
    for doc in DOCS:
        text = open(os.path.join(ROOT, doc), encoding='utf-8').read()
        for m in MARK.finditer(text):
            if m.group(1) not in REGIONS:
                print(f'{doc}: unknown generated region `{m.group(1)}`; known: '
                      f'{", ".join(REGIONS)}', file=sys.stderr)
                sys.exit(2)
            found.append((doc, m.group(1)))
    commands = sorted({REGIONS[r][0] for _, r in found if want_all or not COMMANDS[REGIONS[r][0]][1]})
    outputs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for c in commands:
            outputs[c] = run(c, tmp)
    failed = 0
    checked = 0
    for doc in DOCS:
        path = os.path.join(ROOT, doc)
        text = open(path, encoding='utf-8').read()

        def replace(m):
            nonlocal failed, checked
            command, cut = REGIONS[m.group(1)]
            if command not in outputs:
                return m.group(0)
            fresh = cut(outputs[command])
            checked += 1
            if fresh != m.group(2):
                failed += 1
                sys.stdout.writelines(difflib.unified_diff(
                    m.group(2).splitlines(True), fresh.splitlines(True),
                    f'{doc} ({m.group(1)}, as written)', f'{m.group(1)} (as the command prints it)'))
            return f'<!-- generated: {m.group(1)} -->\n{fresh}<!-- /generated -->'

        new = MARK.sub(replace, text)
        if write and new != text:
            open(path, 'w', encoding='utf-8').write(new)
            print(f'rewrote {doc}', file=sys.stderr)
    skipped = len(found) - checked
    print(f'{checked} generated region(s) checked, {failed} differ'
          + (f', {skipped} left for --all' if skipped else '')
          + (' (rewritten)' if write and failed else ''), file=sys.stderr)
    sys.exit(1 if failed and not write else 0)


if __name__ == '__main__':
    main()
