"""The `teleop` Python package (pyo3): scenarios in, numpy trajectories and summary dicts out."""

import math
import pathlib
import threading
import tomllib

import numpy as np
import pytest

import teleop

ROOT = pathlib.Path(__file__).resolve().parents[2]
PAPER = (ROOT / "scenarios" / "paper.toml").read_text()


def short(text: str, duration: float = 0.5) -> str:
    assert "duration = 10.0" in text and "settle_time = 5.0" in text
    return text.replace("duration = 10.0", f"duration = {duration}", 1).replace(
        "settle_time = 5.0", f"settle_time = {duration / 2}", 1
    )


def test_trajectory_is_numpy_and_matches_independent_values():
    r = teleop.run(short(PAPER))
    tr = r.trajectory
    assert list(tr) == list(teleop.COLUMNS)
    assert all(isinstance(v, np.ndarray) and v.dtype == np.float64 for v in tr.values())
    # 0.5 s at 1 ms: 501 samples from t = 0.
    assert tr["time"].shape == (501,)
    assert tr["time"][0] == 0.0 and abs(tr["time"][-1] - 0.5) < 1e-12
    # The initial end effector from the forward kinematics of the true arms (l1 = l2 = 0.5 m):
    # master at (30°, 135°), slave at (0°, 90°).
    q1, q2 = math.radians(30), math.radians(135)
    xm = (0.5 * math.cos(q1) + 0.5 * math.cos(q1 + q2), 0.5 * math.sin(q1) + 0.5 * math.sin(q1 + q2))
    assert abs(tr["master.x[1]"][0] - xm[0]) < 1e-12 and abs(tr["master.x[2]"][0] - xm[1]) < 1e-12
    assert abs(tr["slave.x[1]"][0] - 0.5) < 1e-12 and abs(tr["slave.x[2]"][0] - 0.5) < 1e-12
    # Δx = xm − xs, sample by sample.
    np.testing.assert_allclose(tr["error.dx[1]"], tr["master.x[1]"] - tr["slave.x[1]"], atol=1e-15)
    # The summary is a dict whose statistics numpy recomputes from the arrays.
    s = r.summary
    assert s["samples"] == 501 and s["scenario"] == "paper" and s["mode"] == "continuous"
    assert s["position_error"]["axis1"]["final"] == tr["error.dx[1]"][-1]
    rms = float(np.sqrt(np.mean(tr["error.dx[2]"] ** 2)))
    assert abs(s["position_error"]["axis2"]["rms"] - rms) < 1e-15
    after = tr["time"] >= 0.25 - 1e-9
    assert s["force_error"]["axis1"]["max_abs_after_settle"] == float(np.max(np.abs(tr["error.df[1]"][after])))
    assert s["theorem"]["all_hold"] is True
    # κ2/κ1 = 9/30 for the paper's gains (docs/src/paper/departures.md, item 3).
    assert abs(s["rate_bound"] - 0.3) < 1e-12


def test_a_dict_runs_like_its_toml_text():
    text = short(PAPER, 0.2)
    table = tomllib.loads(text)
    a, b = teleop.run(text), teleop.run(table)
    for k in ("master.x[1]", "slave.f[2]", "error.df[1]"):
        np.testing.assert_array_equal(a.trajectory[k], b.trajectory[k])
    table["simulation"]["integrator"] = "rosenbrock"
    table["simulation"]["step"] = 1e-3
    c = teleop.run(table)
    # The W-method agrees with RK4 to well within the accuracy pinned in the Rust tests.
    assert np.max(np.abs(c.trajectory["master.x[1]"] - a.trajectory["master.x[1]"])) < 1e-5


def test_bad_scenarios_and_diverging_runs_raise():
    with pytest.raises(ValueError, match="stiffnes"):
        teleop.run(PAPER.replace("mass = 11.6", "mass = 11.6\nstiffnes = 1.0", 1))
    with pytest.raises(ValueError, match="master.true.m1"):
        teleop.run(PAPER.replace("m1 = 2.3", "m1 = -2.3", 1))
    # Sampled and unfiltered: the one-sample-late algebraic loop diverges
    # (docs/src/theory/sampled-stability.md).
    with pytest.raises(teleop.SimulationError, match="diverged at t ="):
        teleop.run(short(PAPER).replace('mode = "continuous"', 'mode = "sampled"', 1))


def test_a_run_too_large_is_refused_naming_the_key_not_killing_the_interpreter():
    # Was: `duration = 1e9` aborted the interpreter (a 272 TB allocation); `step = 1e-300`
    # never returned.
    with pytest.raises(ValueError, match=r"simulation\.duration.*1e9"):
        teleop.run(PAPER.replace("duration = 10.0", "duration = 1e9", 1))
    with pytest.raises(ValueError, match=r"simulation\.step.*integration steps"):
        teleop.run(PAPER.replace("step = 1e-4", "step = 1e-300", 1))


def test_the_gil_is_released_while_a_run_computes():
    # With the GIL held for the whole Rust call, this thread could not count at all between
    # the worker's start of the call and its end; released, it counts freely meanwhile.
    started, finished = threading.Event(), threading.Event()

    def work():
        started.set()
        teleop.run(PAPER)  # 10 s continuous RK4: hundreds of milliseconds
        finished.set()

    t = threading.Thread(target=work)
    t.start()
    started.wait()
    count = 0
    while not finished.is_set():
        count += 1
    t.join()
    assert count > 10_000, f"the main thread ran only {count} iterations during the run"
