"""The exported SSP of the sampled paper scenario in three FMI hosts (fmpy's container FMU,
Ecos, libcosim) for the full 10 s, with and without the disturbance observers.

- The project's own master (`teleop run-fmus`) with the host's coupling runs the same FMUs
  with the same values and agrees with the host to 1e-9 m (the same calls in the same order
  on the same binaries; only the hosts' time arguments, k h accumulated or in nanoseconds,
  differ in the last bits).
- Against `teleop run` of the same scenario (the native sampled loop) the container (the same
  coupling: sensors transferred before the commands) agrees to 1e-9 m, while Ecos and libcosim
  (Jacobi: one extra period in the feedthrough path, and their own initialization sweeps)
  differ by the printed amounts.
- In every host the paper's conclusion holds: after 5 s the position error with the
  observers is at least 10x smaller than the offset without them.
"""

import csv
import os
import pathlib
import subprocess

import numpy as np
import pytest

import ssp_hosts
from conftest import ROOT
from test_dask_sweep import teleop_binary

STOP, STEP = 10.0, 1e-3
OUTPUTS = [(side, f"x[{i}]") for side in ("master", "slave") for i in (1, 2)]


def sampled(name):
    """The paper scenario (with or without observers) sampled at 1 kHz with 10 Hz zoh_state
    filters (the controller FMU's form), stable in the sampled and Jacobi couplings."""
    text = (ROOT / "scenarios" / name).read_text()
    text = text.replace('mode = "continuous"', 'mode = "sampled"', 1)
    head = "[controller.filters]"
    assert head in text
    i = text.index(head)
    j = text.index("\n", i)
    return text[:i] + head + '\nacceleration_hz = 10.0\nforce_hz = 10.0\nform = "zoh_state"' + text[j:]


COUPLING = {"container": "sampled", "ecos": "ecos", "libcosim": "libcosim"}


def positions(path):
    """[n+1, 4] master.x[1..2], slave.x[1..2] from a trajectory.csv."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return np.array([[float(r[f"{c}.{v}"]) for c, v in OUTPUTS] for r in rows])


def run_fmus(scenario, coupling, out):
    """[n+1, 4] positions of `teleop run-fmus SCENARIO --coupling C --out OUT`: the project's
    master with a host's coupling on the same FMUs."""
    p = subprocess.run(
        [str(teleop_binary()), "run-fmus", str(scenario), "--coupling", coupling, "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    return positions(pathlib.Path(out) / "trajectory.csv")


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    """{"with"|"without": (scenario, ssp, native Δx [n+1, 2])} from `teleop export-ssp` and
    `teleop run`."""
    d = tmp_path_factory.mktemp("ssp")
    out = {}
    for key, name in (("with", "paper.toml"), ("without", "paper-no-dob.toml")):
        scenario = d / f"{key}.toml"
        scenario.write_text(sampled(name))
        ssp = d / f"{key}.ssp"
        for args in (["export-ssp", str(scenario), "--out", str(ssp)], ["run", str(scenario), "--out", str(d / key)]):
            p = subprocess.run([str(teleop_binary()), *args], capture_output=True, text=True)
            assert p.returncode == 0, p.stderr
        x = positions(d / key / "trajectory.csv")
        native = x[:, :2] - x[:, 2:]
        assert native.shape == (int(round(STOP / STEP)) + 1, 2)
        out[key] = (scenario, ssp, native)
    return out


def dx(result):
    return np.stack([result[f"master.x[{i}]"] - result[f"slave.x[{i}]"] for i in (1, 2)], axis=1)


def run(host, ssp, workdir):
    if host == "container":
        return ssp_hosts.run_container(ssp, STOP, STEP, OUTPUTS, workdir)
    if host == "ecos":
        return ssp_hosts.run_ecos(ssp, STOP, STEP, OUTPUTS)
    return ssp_hosts.run_libcosim(ssp, STOP, STEP, OUTPUTS, workdir)


@pytest.mark.parametrize("host", ["container", "ecos", "libcosim"])
def test_the_papers_conclusion_holds_in_the_host(host, cases, tmp_path, monkeypatch):
    # Ecos leaves the unpacked SSP in TMPDIR: one per test, removed with tmp_path.
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    n = int(round(STOP / STEP))
    errors, offsets = {}, {}
    for key, (scenario, ssp, native) in cases.items():
        r = run(host, ssp, tmp_path)
        t, e = r["time"], dx(r)
        # One row per communication point, from the end of initialization.
        assert len(t) == n + 1
        assert np.allclose(t, np.arange(n + 1) * STEP, atol=1e-9)
        # Ecos ignores FMU errors (frozen outputs): the run must have moved and stayed finite.
        assert np.all(np.isfinite(e)) and np.ptp(e[:, 0]) > 1e-3
        # The project's master with the host's coupling on the same FMUs and values.
        mine = run_fmus(scenario, COUPLING[host], tmp_path / f"own-{key}")
        hosts = np.stack([r[f"{c}.{v}"] for c, v in OUTPUTS], axis=1)
        agree = np.abs(hosts - mine).max()
        print(f"{host}, {key} observers: max |x - x(teleop run-fmus --coupling {COUPLING[host]})| = {agree:.3e} m")
        assert agree < 1e-9, agree
        diff = np.abs(e - native).max()
        print(f"{host}, {key} observers: max |dx - dx(teleop run)| over 10 s = {diff:.3e} m")
        norm = np.linalg.norm(e, axis=1)
        late = t >= 5.0 - 1e-9
        errors[key], offsets[key] = norm[late].max(), norm[late].min()
        if host == "container":
            # The same coupling, FMUs bit for bit the native components: only the time grid
            # (t = n h here, k h there, the same products) and summation order may differ.
            assert diff < 1e-9, diff
        else:
            # One period more delay in the feedthrough path and other initial commands (the
            # hosts' initialization sweeps): visible, but small against the paper's 0.1 m
            # initial offset.
            assert 1e-6 < diff < 0.05, diff
    print(
        f"{host}: after 5 s max |dx| with observers {errors['with']:.3e} m, "
        f"min |dx| without {offsets['without']:.3e} m"
    )
    assert 10 * errors["with"] <= offsets["without"]


def test_the_exported_package_is_valid_ssp_1_0(cases):
    """SystemStructure.ssd and every .ssv of the exported packages (with the site FMUs' real
    parameter sets) against fmpy's SSP 1.0 XSDs."""
    import zipfile

    import fmpy.ssp
    from lxml import etree

    schema = pathlib.Path(fmpy.ssp.__file__).parent / "schema"
    ssd = etree.XMLSchema(etree.parse(str(schema / "SystemStructureDescription.xsd")))
    ssv = etree.XMLSchema(etree.parse(str(schema / "SystemStructureParameterValues.xsd")))
    for _, ssp, _ in cases.values():
        with zipfile.ZipFile(ssp) as z:
            names = z.namelist()
            ssd.assertValid(etree.fromstring(z.read("SystemStructure.ssd")))
            sets = sorted(n for n in names if n.endswith(".ssv"))
            assert sets == ["resources/controller.ssv", "resources/master.ssv", "resources/slave.ssv"]
            for n in sets:
                ssv.assertValid(etree.fromstring(z.read(n)))
            fmus = {"resources/dob_teleop.fmu", "resources/master_site.fmu", "resources/slave_site.fmu"}
            assert fmus <= set(names)
