"""Scale the benchmark out with Dask: each `contextflow bench --shard I/N` is
a task, and `contextflow merge` joins the shards into exactly the tables the
unsharded run prints.

Locally (a process per shard on this machine):

    python examples/dask_shards.py --shards 4 -- --generate 30 --seed 3

On a cluster, pass `--scheduler tcp://HOST:8786` (a dask.distributed
scheduler whose workers have the `contextflow` command and the data).
"""

import argparse
import pathlib
import shutil
import subprocess
import tempfile

import dask


def shard(cli, bench_args, index, count, out):
    """One shard: its own output folder, no traces (the merge does not read them)."""
    subprocess.run(
        [cli, "bench", *bench_args, "--shard", f"{index}/{count}", "-j", "1", "-q",
         "--traces", "none", "--out", str(out)],
        check=True, capture_output=True,
    )
    return str(out)


def run(cli, bench_args, shards, out, scheduler="processes"):
    """Runs `shards` shard tasks under Dask and merges them into `out`."""
    out = pathlib.Path(out)
    work = pathlib.Path(tempfile.mkdtemp(prefix="contextflow-shards-"))
    try:
        tasks = [dask.delayed(shard)(cli, bench_args, i, shards, work / f"shard{i}") for i in range(shards)]
        if scheduler.startswith("tcp://"):
            from dask.distributed import Client

            with Client(scheduler):
                dirs = dask.compute(*tasks)
        else:
            dirs = dask.compute(*tasks, scheduler=scheduler)
        subprocess.run([cli, "merge", *dirs, "--out", str(out)], check=True, capture_output=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--shards", type=int, default=4)
    p.add_argument("--cli", default="contextflow", help="the contextflow command")
    p.add_argument("--scheduler", default="processes", help="processes, threads, or tcp://HOST:PORT")
    p.add_argument("--out", default="target/bench-dask")
    p.add_argument("bench_args", nargs="*", help="arguments for `contextflow bench` (after --)")
    a = p.parse_args()
    out = run(a.cli, a.bench_args, a.shards, a.out, a.scheduler)
    print((out / "tables.md").read_text())


if __name__ == "__main__":
    main()
