"""`python -m teleop.sweep` on a 2-worker LocalCluster gives the same runs.csv as `teleop sweep`."""

import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def teleop_binary() -> pathlib.Path:
    """`$TELEOP_BIN`, else the `teleop` that `cargo test` (scripts/test) or `cargo build` made."""
    if os.environ.get("TELEOP_BIN"):
        return pathlib.Path(os.environ["TELEOP_BIN"])
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    found = [p for p in (target / "debug" / "teleop", target / "release" / "teleop") if p.is_file()]
    if not found:
        pytest.fail(f"no teleop binary under {target}: build it with `cargo build -p teleop`")
    return max(found, key=lambda p: p.stat().st_mtime)


SWEEP = """name = "dask-small"
base = "{base}"
samples = 6
seed = 5
[set.simulation]
mode = "sampled"
integrator = "rosenbrock"
step = 1e-3
duration = 1.0
output_interval = 1e-2
[set.summary]
settle_time = 0.5
[set.controller.filters]
acceleration_hz = 20.0
force_hz = 20.0
form = "zoh_state"
[[parameter]]
key = "hand.stiffness"
distribution = "log_uniform"
low = 100.0
high = 500.0
[[parameter]]
name = "cutoff"
keys = ["controller.filters.acceleration_hz", "controller.filters.force_hz"]
distribution = "grid"
values = [10.0, 80.0]
"""


def test_dask_sweep_equals_the_cli_sweep(tmp_path):
    sweep = tmp_path / "small.toml"
    sweep.write_text(SWEEP.format(base=ROOT / "scenarios" / "paper.toml"))
    cli, dask = tmp_path / "cli", tmp_path / "dask"
    o = subprocess.run(
        [str(teleop_binary()), "sweep", str(sweep), "--out", str(cli)], capture_output=True, text=True
    )
    assert o.returncode == 0, o.stderr
    o = subprocess.run(
        [sys.executable, "-m", "teleop.sweep", str(sweep), "--out", str(dask), "--workers", "2"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert o.returncode == 0, o.stderr
    assert "12 runs" in o.stdout
    a, b = (cli / "runs.csv").read_text(), (dask / "runs.csv").read_text()
    assert a == b
    rows = a.splitlines()
    assert len(rows) == 13 and rows[0].startswith("run,hand.stiffness,cutoff,outcome,")
    # The 80 Hz cutoff at 1 ms is beyond the sampled loop's stable region with `zoh_state` filters
    # (fc·h ≲ 0.03, docs/src/theory/sampled-stability.md; the digital form's boundary is about twice that),
    # the 10 Hz one inside it: grid point 0 converges, grid point 1 diverges.
    outcomes = [r.split(",")[3] for r in rows[1:]]
    assert outcomes[:6] == ["stable"] * 6 and outcomes[6:] == ["diverged"] * 6
    for f in ("summary.md", "hist_max_dx_after_m.png", "scatter_hand_stiffness.png"):
        assert (dask / f).is_file(), f
    assert not (dask / "runs.journal").exists()


def test_dask_sweep_reports_a_bad_file_naming_the_key(tmp_path):
    sweep = tmp_path / "bad.toml"
    sweep.write_text(SWEEP.format(base=ROOT / "scenarios" / "paper.toml").replace("hand.stiffness", "hand.stifness"))
    o = subprocess.run(
        [sys.executable, "-m", "teleop.sweep", str(sweep), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert o.returncode == 1
    assert "parameter[1].key (hand.stifness)" in o.stderr, o.stderr


def test_a_dask_sweep_whose_worker_is_killed_mid_run_gives_the_same_runs_csv(tmp_path):
    """SIGKILL one of two worker processes while it computes; Dask's nanny restarts it and the
    scheduler runs its tasks again: nothing is lost or doubled, `runs.csv` is the CLI's."""
    import signal
    import threading

    from distributed import Client, LocalCluster

    from teleop import sweep as runner

    sweep = tmp_path / "kill.toml"
    sweep.write_text(SWEEP.format(base=ROOT / "scenarios" / "paper.toml"))
    cli, dask = tmp_path / "cli", tmp_path / "dask"
    o = subprocess.run(
        [str(teleop_binary()), "sweep", str(sweep), "--out", str(cli)], capture_output=True, text=True
    )
    assert o.returncode == 0, o.stderr
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    killed = []

    def kill_a_worker_once_busy():
        # The first worker seen computing a task (one run per task, batch = 1) is killed.
        for _ in range(6000):
            busy = [w for w, tasks in client.processing().items() if tasks]
            if busy:
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
            threading.Event().wait(0.01)

    killer = threading.Thread(target=kill_a_worker_once_busy)
    killer.start()
    try:
        files = runner.run_sweep(str(sweep), str(dask), scheduler=cluster.scheduler_address, batch=1, progress=False)
    finally:
        killer.join()
        client.close()
        cluster.close()
    assert killed, "no worker was seen busy"
    assert (dask / "runs.csv").read_text() == (cli / "runs.csv").read_text()
    assert str(dask / "runs.csv") in files
