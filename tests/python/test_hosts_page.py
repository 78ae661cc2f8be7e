"""The book's three host scripts (docs/src/fmi/hosts.md) run as written on the package of the
sampled paper scenario, write their PNG, and compute the Δx of the project's master with the
host's coupling (`teleop run-fmus`, which test_ssp_hosts.py shows equal to each host)."""

import re
import subprocess

import numpy as np
import pytest

from conftest import ROOT
from test_dask_sweep import teleop_binary
from test_ssp_hosts import positions, sampled

COUPLING = {"container": "sampled", "ecos": "ecos", "libcosim": "libcosim"}
PAGE = "docs/src/fmi/hosts.md"


def scripts():
    text = (ROOT / PAGE).read_text()
    found = dict(re.findall(r"```python\n# host: (\w+)\n(.*?)```", text, re.S))
    assert set(found) == set(COUPLING), found.keys()
    return found


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    d = tmp_path_factory.mktemp("hosts-page")
    scenario = d / "paper-sampled.toml"
    scenario.write_text(sampled("paper.toml"))
    p = subprocess.run(
        [str(teleop_binary()), "export-ssp", str(scenario), "--out", str(d / "paper.ssp")],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    return scenario, d / "paper.ssp"


@pytest.mark.parametrize("host", sorted(COUPLING))
def test_the_host_script_runs_and_plots(host, package, tmp_path, monkeypatch):
    scenario, ssp = package
    (tmp_path / "paper.ssp").symlink_to(ssp)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    code = scripts()[host].replace('"tests/python"', repr(str(ROOT / "tests" / "python")))
    ns = {}
    exec(compile(code, f"{PAGE} ({host})", "exec"), ns)
    png = tmp_path / f"{host}.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    dx = np.array(ns["dx"])
    dx = dx if dx.shape[-1] == 2 else dx.T
    p = subprocess.run(
        [str(teleop_binary()), "run-fmus", str(scenario), "--coupling", COUPLING[host], "--out", str(tmp_path / "own")],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    x = positions(tmp_path / "own" / "trajectory.csv")
    # The same FMUs, values and coupling: equal to round-off (test_ssp_hosts.py: <= 7e-16 m).
    np.testing.assert_allclose(dx, x[:, :2] - x[:, 2:], rtol=0, atol=1e-9)
