"""Scale-out from Python: `bench --shard I/N` tasks run by Dask, merged into
the tables the unsharded run prints."""

import json
import subprocess
import sys

from conftest import REPO

sys.path.insert(0, str(REPO / "examples"))

import dask_shards  # noqa: E402


def test_dask_shards_merge_into_the_unsharded_tables(cli, tmp_path):
    bench = ["--generate", "4", "--seed", "11", "--agents", "contextflow,exec-driven,full-replan"]
    merged = dask_shards.run(cli, bench, shards=3, out=tmp_path / "merged", scheduler="processes")
    whole = tmp_path / "whole"
    subprocess.run([cli, "bench", *bench, "-q", "--traces", "none", "--out", str(whole)],
                   cwd=REPO, check=True, capture_output=True)
    for f in ("tables.md", "episodes.jsonl"):
        assert (merged / f).read_text() == (whole / f).read_text(), f
    # Every run is there once: 4 episodes per split, 2 splits, 3 agents.
    runs = [json.loads(line) for line in (merged / "episodes.jsonl").read_text().splitlines()]
    assert len(runs) == 4 * 2 * 3
    assert len({(r["split"], r["episode"], r["agent"]) for r in runs}) == len(runs)
