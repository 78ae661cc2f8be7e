"""A non-default Enumeration parameter in each host: `filter.form = digital` (the controller
FMU's start value is zoh_state) in the exported SSP of the sampled paper scenario.

The observable is the trajectory: the two forms differ by one period of delay in the filtered
accelerations and forces, which with 10 Hz filters at 1 kHz moves the arms by about a
millimetre within 0.2 s (measured: 0.7 mm in the sampled coupling, 1.5 mm in Ecos'), far
above the 1e-9 m at which a host and `teleop run-fmus` agree on the same FMUs and values
(test_ssp_hosts.py). So a host run equal to `teleop run-fmus` of the digital scenario and
at least 1e-4 m away from the zoh_state one has set the kind, and the reverse has not.

- fmpy's container FMU: the Enumeration is exposed as an Integer container parameter, which
  the container sets on the FMU with fmi2SetInteger: the kind takes effect.
- Ecos and libcosim ignore an `ssv:Integer` value for an Enumeration variable (Ecos with a
  warning, libcosim silently) and refuse `ssv:Enumeration` (Ecos: "Unknown XML node in
  ssv:Parameter encountered!", libcosim aborts in ssp_parser.cpp): they run the start value.
  These tests pin that, so a host version that starts applying them fails here and the
  docs/src/fmi/hosts.md must change.
"""

import csv
import subprocess

import numpy as np
import pytest

import ssp_hosts
from conftest import ROOT
from test_dask_sweep import teleop_binary

STOP, STEP = 0.2, 1e-3
OUTPUTS = [(side, f"x[{i}]") for side in ("master", "slave") for i in (1, 2)]
COUPLING = {"container": "sampled", "ecos": "ecos", "libcosim": "libcosim"}
AGREE, APART = 1e-9, 1e-4


def scenario(form):
    text = (ROOT / "scenarios" / "paper.toml").read_text()
    text = text.replace('mode = "continuous"', 'mode = "sampled"', 1).replace("duration = 10.0", f"duration = {STOP}", 1)
    head = "[controller.filters]"
    i = text.index(head)
    j = text.index("\n", i)
    return text[:i] + head + f'\nacceleration_hz = 10.0\nforce_hz = 10.0\nform = "{form}"' + text[j:]


def positions(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return np.array([[float(r[f"{c}.{v}"]) for c, v in OUTPUTS] for r in rows])


def teleop(*args):
    p = subprocess.run([str(teleop_binary()), *map(str, args)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The digital scenario's SSP, and `teleop run-fmus` of both forms in every coupling."""
    d = tmp_path_factory.mktemp("enum")
    own = {}
    for form in ("digital", "zoh_state"):
        path = d / f"{form}.toml"
        path.write_text(scenario(form))
        if form == "digital":
            teleop("export-ssp", path, "--out", d / "digital.ssp")
        for coupling in set(COUPLING.values()):
            out = d / f"{form}-{coupling}"
            teleop("run-fmus", path, "--coupling", coupling, "--out", out)
            own[(form, coupling)] = positions(out / "trajectory.csv")
    return d / "digital.ssp", own


def run(host, ssp, workdir):
    if host == "container":
        return ssp_hosts.run_container(ssp, STOP, STEP, OUTPUTS, workdir)
    if host == "ecos":
        return ssp_hosts.run_ecos(ssp, STOP, STEP, OUTPUTS)
    return ssp_hosts.run_libcosim(ssp, STOP, STEP, OUTPUTS, workdir)


def distances(host, runs, tmp_path):
    ssp, own = runs
    r = run(host, ssp, tmp_path)
    x = np.stack([r[f"{c}.{v}"] for c, v in OUTPUTS], axis=1)
    d = {form: np.abs(x - own[(form, COUPLING[host])]).max() for form in ("digital", "zoh_state")}
    print(f"{host}: max |x - x(run-fmus)| digital {d['digital']:.3e} m, zoh_state {d['zoh_state']:.3e} m")
    return d


def test_a_non_default_enumeration_reaches_the_fmu_in_the_container(runs, tmp_path):
    d = distances("container", runs, tmp_path)
    assert d["digital"] < AGREE and d["zoh_state"] > APART, d


@pytest.mark.parametrize("host", ["ecos", "libcosim"])
def test_ecos_and_libcosim_run_the_enumerations_start_value(host, runs, tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # Ecos leaves the unpacked SSP there
    d = distances(host, runs, tmp_path)
    assert d["zoh_state"] < AGREE and d["digital"] > APART, d
