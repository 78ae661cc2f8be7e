"""Run a teleop sweep on dask.distributed.

    python -m teleop.sweep SWEEP.toml [--out DIR] [--scheduler ADDRESS] [--workers N]

The same sweep file and seed give the same ``runs.csv`` as ``teleop sweep``: every run is
computed by the same Rust code (``teleop._native``), rows are formatted there, and the table is
written in run order. Without ``--scheduler`` a ``LocalCluster`` with one single-threaded worker
process per core is started; with ``--scheduler tcp://HOST:8786`` the runs go to an existing
cluster, whose workers need the ``teleop`` package installed (the sweep and base scenario texts
travel with the tasks, so no shared file system is needed). Finished runs are journaled in
``DIR/runs.journal`` as they arrive: run the same command again after an interruption and only
the missing runs are computed (the journal is the one ``teleop sweep`` uses, so either tool can
resume the other's sweep).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Dict, List, Sequence

from ._native import Journal, SweepSpec

_SPECS: Dict[str, SweepSpec] = {}


def _spec(text: str, base_text: str) -> SweepSpec:
    """The sweep on a worker, parsed once per process."""
    key = f"{hash(text)}:{hash(base_text)}:{len(text)}:{len(base_text)}"
    spec = _SPECS.get(key)
    if spec is None:
        spec = _SPECS[key] = SweepSpec.from_texts(text, base_text)
    return spec


def run_batch(text: str, base_text: str, runs: Sequence[int]) -> List[tuple]:
    """A Dask task: simulates ``runs`` (GIL released) and returns ``(run, row)`` pairs."""
    rows = _spec(text, base_text).rows(list(runs))
    return list(zip(runs, rows))


class Progress:
    """A progress bar with ETA on stderr (a line every few seconds when not a terminal)."""

    def __init__(self, total: int, done: int, label: str):
        self.total, self.done, self.label = total, done, label
        self.start, self.start_done = time.monotonic(), done
        self.tty = sys.stderr.isatty()
        self.last = 0.0

    def update(self, done: int) -> None:
        self.done = done
        now = time.monotonic()
        if not self.tty and now - self.last < 5.0 and done < self.total:
            return
        self.last = now
        elapsed = now - self.start
        rate = (done - self.start_done) / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else float("nan")
        width = 40
        filled = int(width * done / max(self.total, 1))
        bar = "=" * filled + (">" if filled < width else "") + " " * (width - filled - 1)
        line = (
            f"{self.label:>14} [{bar[:width]}] {done}/{self.total} runs, "
            f"{elapsed:.0f} s (eta {eta:.0f} s)"
        )
        sys.stderr.write(("\r" if self.tty else "") + line + ("" if self.tty else "\n"))
        sys.stderr.flush()

    def close(self) -> None:
        if self.tty:
            sys.stderr.write("\n")


def run_sweep(
    path: str,
    out: str,
    scheduler: str | None = None,
    workers: int | None = None,
    batch: int | None = None,
    progress: bool = True,
) -> List[str]:
    """Runs the sweep at ``path`` into ``out`` on Dask; returns the files written."""
    from distributed import Client, LocalCluster, as_completed

    spec = SweepSpec.load(path)
    spec.check()
    journal = Journal(spec, out)
    for line in journal.discarded():
        # Unverified journal lines (a torn or edited row): their runs are pending again.
        print(f"teleop.sweep: {out}/runs.journal {line}: not trusted, run again", file=sys.stderr)
    pending = journal.pending()
    total = spec.runs
    bar = Progress(total, total - len(pending), spec.name) if progress else None
    if pending:
        if scheduler:
            client, cluster = Client(scheduler), None
        else:
            n = workers or os.cpu_count() or 1
            cluster = LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None
            )
            client = Client(cluster)
        try:
            n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
            # Several runs per task amortise Dask's per-task overhead (~1 ms) over runs of
            # ~10 ms; small enough batches keep every worker busy to the end.
            size = batch or max(1, min(16, len(pending) // (8 * n_workers)))
            batches = [pending[i : i + size] for i in range(0, len(pending), size)]
            # By reference to the installed module (not `__main__` under `python -m`), so that
            # each worker keeps its parsed sweep between tasks.
            from teleop import sweep as module

            futures = client.map(
                module.run_batch, [spec.text] * len(batches), [spec.base_text] * len(batches), batches,
                pure=False,
            )
            done = total - len(pending)
            for future in as_completed(futures):
                pairs = future.result()
                for run, row in pairs:
                    journal.record(run, row)
                done += len(pairs)
                if bar:
                    bar.update(done)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    if bar:
        bar.update(total)
        bar.close()
    return [str(p) for p in journal.finish()]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m teleop.sweep",
        description="Run a teleop sweep (the file `teleop sweep` reads) on dask.distributed.",
    )
    parser.add_argument("sweep", help="sweep file (TOML)")
    parser.add_argument("--out", default=None, help="output directory [out/<sweep name>]")
    parser.add_argument(
        "--scheduler", default=None, metavar="ADDRESS",
        help="address of an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 "
        "[default: a LocalCluster on this machine]",
    )
    parser.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes [cores]")
    parser.add_argument("--batch", type=int, default=None, help="runs per Dask task [automatic]")
    args = parser.parse_args(argv)
    try:
        spec = SweepSpec.load(args.sweep)
        out = args.out or os.path.join("out", spec.name)
        started = time.monotonic()
        files = run_sweep(args.sweep, out, args.scheduler, args.workers, args.batch)
    except (ValueError, OSError) as e:
        print(f"teleop.sweep: error: {e}", file=sys.stderr)
        return 1
    print(f"{spec.runs} runs in {time.monotonic() - started:.1f} s")
    print("wrote " + ", ".join(os.path.basename(f) for f in files) + f" in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
