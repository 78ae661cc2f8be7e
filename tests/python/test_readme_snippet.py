"""The fmpy snippet of the README and of the book's FMU page runs as written and prints the
commands the laws predict."""

import contextlib
import io
import os
import re

import numpy as np
import pytest
from conftest import ROOT, fmu_path

import dob_reference as ref


def fmpy_snippet(page: str) -> str:
    text = (ROOT / page).read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "simulate_fmu" in b]
    assert blocks, f"{page} has an fmpy snippet"
    return blocks[0]


@pytest.mark.parametrize("page", ["README.md", "docs/src/fmi/fmus.md"])
def test_the_fmpy_snippet_prints_the_laws_commands(page, model_description):
    code = fmpy_snippet(page).replace("'target/fmu/dob_teleop.fmu'", repr(str(fmu_path())))
    out = io.StringIO()
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        with contextlib.redirect_stdout(out):
            exec(compile(code, page, "exec"), {})
    finally:
        os.chdir(cwd)
    printed = np.array([float(v) for v in out.getvalue().split()])
    # The independent numpy controller at the FMU's input start values.
    start = {v.name: float(v.start) for v in model_description.modelVariables
             if v.causality == "input"}
    u0 = np.array([start[n] for n in ref.INPUT_NAMES])
    expected, _ = ref.Controller(u0).evaluate(u0)
    idx = [ref.OUTPUT_NAMES.index(n) for n in ("master.f[1]", "master.f[2]", "slave.f[1]", "slave.f[2]")]
    # Same formulas in another language: agreement to round-off (1e-10 relative).
    np.testing.assert_allclose(printed, expected[idx], rtol=1e-10, atol=1e-10)


def test_the_readme_python_package_snippet_runs_the_paper_scenario():
    import teleop

    text = (ROOT / "README.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "teleop.run" in b]
    assert blocks, "README has a teleop.run snippet"
    ns = {}
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        exec(compile(blocks[0], "README.md", "exec"), ns)
    finally:
        os.chdir(cwd)
    r = ns["r"]
    # The run the snippet names: the paper scenario, every CSV column, 10 s at 1 ms.
    assert r.summary["scenario"] == "paper"
    assert list(r.trajectory) == list(teleop.COLUMNS)
    # 10 s at the scenario's 1 ms output interval, t = 0 included (times are multiples of the
    # interval computed in floating point: equal to round-off).
    assert abs(r.trajectory["time"][-1] - 10.0) < 1e-9 and len(r.trajectory["time"]) == 10001
    assert set(r.summary["position_error"]["axis1"]) == {"final", "rms", "max_abs_after_settle"}
