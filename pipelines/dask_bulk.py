#!/usr/bin/env python3
"""Run a drilltwin pipeline over many machines with Dask distributed.

    pipelines/dask_bulk.py PIPELINE.toml --root ROOT --shards N [--scheduler ADDRESS | --cluster slurm]

1. Fans ``drilltwin run PIPELINE --shard i/N --out ROOT/shards/i`` out as N Dask tasks. Each task
   runs drilltwin as a subprocess on a worker; only the shardable stages run there (simulate,
   ingest, and classify with ``models_from``), each on its share of the runs or recordings.
2. Runs ``drilltwin merge --out ROOT/merged ROOT/shards/0 ... ROOT/shards/N-1``: the merged
   datasets are those a single-machine run writes, byte for byte.
3. Runs ``drilltwin run PIPELINE --out ROOT/merged``: the merged stages are cached, the rest of the
   pipeline (features, train, fatigue, life, the report, ...) runs on the driver's machine.

ROOT must be a path that the workers and the driver see alike (a shared file system on a cluster),
and so must the working directory (shards run in the driver's, so relative input paths of the
pipeline resolve as in a local run); ``drilltwin`` must be on the workers' PATH (or give
``--drilltwin``). Tasks are idempotent: a shard writes into a fresh temporary directory next to
``ROOT/shards/i`` and renames it into place when drilltwin has finished, so a task that Dask
retries or reschedules (a worker lost mid-batch) starts clean, and a finished shard is never
half-overwritten.

Where the workers come from:

- no option: a ``LocalCluster`` on this machine bound to 127.0.0.1 (``--local-workers``, one
  thread each; drilltwin's own threads per shard are ``--threads``);
- ``--scheduler tcp://HOST:8786``: an existing scheduler, e.g. the one ``dask scheduler`` prints,
  the Dask Helm chart's ``<release>-scheduler`` service on Kubernetes (or a ``kubectl
  port-forward`` to it), or a dask-kubernetes ``KubeCluster``'s ``scheduler_address``;
- ``--cluster slurm --jobs J``: a dask-jobqueue ``SLURMCluster`` configured from
  ``~/.config/dask/jobqueue.yaml`` (queue, cores, memory, walltime), scaled to J jobs.

Exit codes, as drilltwin's: 0 everything succeeded; 1 the batch finished but some items (runs,
recordings) failed, in a shard or in the final run; 2 nothing usable: a shard, the merge or the
final run failed fatally, or the cluster could not be reached. See docs/scale.md.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import uuid
from pathlib import Path


def _die_with_parent() -> None:
    """In the child: get SIGKILL when the worker that started it dies (Linux prctl PR_SET_PDEATHSIG),
    so a lost worker leaves no drilltwin process writing behind the rescheduled task."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except OSError:
        pass


def run_shard(drilltwin: str, pipeline: str, shards_dir: str, index: int, count: int, threads: int | None,
              cwd: str) -> dict:
    """One Dask task: ``drilltwin run --shard index/count`` into ``shards_dir/index``.

    Runs on a worker, in the driver's working directory ``cwd`` (relative input paths of the
    pipeline resolve against it, as in a local run). Returns the exit code and the tail of the output; raises on exit code 2 (or a
    crash) so that Dask retries the task. The shard's directory only ever holds a finished shard.
    """
    final = Path(shards_dir) / str(index)
    tmp = Path(shards_dir) / f".{index}.tmp-{uuid.uuid4().hex}"
    tmp.mkdir(parents=True)
    cmd = [drilltwin, "--quiet", "--out", str(tmp)]
    if threads:
        cmd += ["--threads", str(threads)]
    cmd += ["run", pipeline, "--shard", f"{index}/{count}", "--no-report"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, preexec_fn=_die_with_parent)
        if proc.returncode not in (0, 1):
            raise RuntimeError(
                f"shard {index}/{count}: `{' '.join(cmd)}` exited with {proc.returncode}:\n{proc.stderr[-4000:]}"
            )
        if final.exists():
            # An earlier attempt of this task finished (its worker was lost after the rename):
            # the shard is deterministic, so that copy is as good as this one.
            shutil.rmtree(tmp)
        else:
            tmp.rename(final)
        return {"index": index, "returncode": proc.returncode, "stderr": proc.stderr[-2000:], "worker": _worker_name()}
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _worker_name() -> str:
    """The Dask worker's name, for the driver's report of where each shard ran."""
    try:
        from dask.distributed import get_worker

        return str(get_worker().name)
    except (ImportError, ValueError):
        return "?"


def make_client(args: argparse.Namespace):
    """A Dask client for the scheduler, Slurm cluster or local cluster the arguments name."""
    from dask.distributed import Client, LocalCluster

    if args.scheduler:
        return Client(args.scheduler, timeout=args.connect_timeout), None
    if args.cluster == "slurm":
        from dask_jobqueue import SLURMCluster  # pip install dask-jobqueue

        cluster = SLURMCluster()
        cluster.scale(jobs=args.jobs)
        return Client(cluster), cluster
    cluster = LocalCluster(
        n_workers=args.local_workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )
    return Client(cluster), cluster


def run_local(cmd: list[str]) -> int:
    """Runs a drilltwin command on the driver's machine, output passed through."""
    print("+ " + " ".join(cmd), flush=True)
    return subprocess.run(cmd).returncode


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="See docs/scale.md.")
    p.add_argument("pipeline", help="pipeline file (pipelines/*.toml); the same path must work on the workers")
    p.add_argument("--root", required=True, type=Path, help="batch directory: ROOT/shards/i and ROOT/merged")
    p.add_argument("--shards", required=True, type=int, help="number of shards (tasks)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786")
    where.add_argument("--cluster", choices=["local", "slurm"], default="local",
                       help="start a cluster: local (default) or slurm (dask-jobqueue)")
    p.add_argument("--local-workers", type=int, default=2, help="LocalCluster workers (default 2)")
    p.add_argument("--jobs", type=int, default=1, help="Slurm jobs to start with --cluster slurm (default 1)")
    p.add_argument("--drilltwin", default="drilltwin", help="drilltwin binary on the workers and here")
    p.add_argument("--threads", type=int, help="drilltwin --threads per shard (default: all cores of the worker)")
    p.add_argument("--retries", type=int, default=2, help="retries of a failed shard task (default 2)")
    p.add_argument("--connect-timeout", default="30s", help="how long to wait for --scheduler (default 30s)")
    p.add_argument("--no-finish", action="store_true",
                   help="stop after the merge (do not run the rest of the pipeline on ROOT/merged)")
    p.add_argument("--force", action="store_true",
                   help="also clear ROOT/merged first (ROOT/shards is always cleared; without --force the final "
                        "run reuses what is cached in ROOT/merged)")
    args = p.parse_args(argv)
    if args.shards < 1:
        p.error("--shards must be at least 1")

    pipeline = os.path.abspath(args.pipeline)
    root = args.root.resolve()
    shards_dir = root / "shards"
    merged = root / "merged"
    if args.force:
        shutil.rmtree(merged, ignore_errors=True)
    # Shards of an earlier batch would be merged with this one's: always start the shard set clean.
    shutil.rmtree(shards_dir, ignore_errors=True)
    shards_dir.mkdir(parents=True)

    try:
        client, cluster = make_client(args)
    except Exception as e:  # noqa: BLE001 - any connection problem is fatal for the batch
        print(f"dask_bulk: cannot reach the Dask cluster: {e}", file=sys.stderr)
        return 2
    failed_items = False
    try:
        futures = [
            client.submit(run_shard, args.drilltwin, pipeline, str(shards_dir), i, args.shards, args.threads, os.getcwd(),
                          key=f"drilltwin-shard-{i}-of-{args.shards}-{uuid.uuid4().hex[:8]}",
                          retries=args.retries, pure=False)
            for i in range(args.shards)
        ]
        fatal = []
        for f in futures:
            try:
                r = f.result()
            except Exception as e:  # noqa: BLE001 - report every shard, then stop
                fatal.append(str(e))
                continue
            failed_items |= r["returncode"] == 1
            print(f"shard {r['index']}/{args.shards}: exit {r['returncode']} on {r['worker']}", flush=True)
        if fatal:
            for e in fatal:
                print(f"dask_bulk: {e}", file=sys.stderr)
            return 2
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

    shard_roots = [str(shards_dir / str(i)) for i in range(args.shards)]
    if run_local([args.drilltwin, "--out", str(merged), "merge", *shard_roots]) != 0:
        return 2
    if args.no_finish:
        return 1 if failed_items else 0
    cmd = [args.drilltwin, "--out", str(merged)]
    if args.threads:
        cmd += ["--threads", str(args.threads)]
    rc = run_local(cmd + ["run", pipeline])
    if rc not in (0, 1):
        return 2
    return 1 if (failed_items or rc == 1) else 0


if __name__ == "__main__":
    sys.exit(main())
