"""The exported SSP of a rapier contact scenario (scenarios/contact-rigid.toml: the slave
pushed into a rigid wall by rapier's contact solver, with master_site_rapier and
slave_site_rapier) in fmpy's container FMU, against the project's own master in the same
coupling (`teleop run-fmus --coupling sampled`).

The container runs the same calls in the same order on the same binaries (sensor connections
first: the sampled coupling), so the two agree to round-off of the time arguments (k h
accumulated there, n h here): 1e-9 m on positions, 1e-6 N on the contact force (the wall's
force is its impulse over 1e-4 s, a division that scales a 1e-13 N.s difference by 1e4).
"""

import csv
import subprocess

import numpy as np

import ssp_hosts
from conftest import ROOT
from test_dask_sweep import teleop_binary

STEP = 1e-3
STOP = 4.0  # the push (0.5-2.5 s ramp) reaches and holds the wall from about 1 s
OUTPUTS = [(side, f"x[{i}]") for side in ("master", "slave") for i in (1, 2)] + [
    ("slave", "contact.force[1]"),
    ("slave", "contact.penetration"),
]


def test_the_rapier_contact_scenario_runs_in_fmpys_container_as_in_teleop_run_fmus(tmp_path):
    text = (ROOT / "scenarios" / "contact-rigid.toml").read_text()
    assert "duration = 10.0" in text
    scenario = tmp_path / "contact.toml"
    scenario.write_text(text.replace("duration = 10.0", f"duration = {STOP}", 1))
    ssp = tmp_path / "contact.ssp"
    own = tmp_path / "own"
    for args in (
        ["export-ssp", str(scenario), "--out", str(ssp)],
        ["run-fmus", str(scenario), "--coupling", "sampled", "--out", str(own)],
    ):
        p = subprocess.run([str(teleop_binary()), *args], capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
    comps, _, _ = ssp_hosts.read_structure(ssp)
    assert [s for _, s in comps] == [
        "resources/dob_teleop.fmu",
        "resources/master_site_rapier.fmu",
        "resources/slave_site_rapier.fmu",
    ]
    r = ssp_hosts.run_container(ssp, STOP, STEP, OUTPUTS, tmp_path)
    n = int(round(STOP / STEP))
    assert len(r["time"]) == n + 1
    with open(own / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == n + 1
    for c, v in OUTPUTS:
        # trajectory.csv names the slave's contact outputs without the side.
        column = v if v.startswith("contact.") else f"{c}.{v}"
        mine = np.array([float(row[column]) for row in rows])
        host = r[f"{c}.{v}"]
        d = np.abs(host - mine).max()
        tol = 1e-6 if "force" in v else 1e-9
        print(f"container vs run-fmus, {c}.{v}: max |difference| = {d:.3e}")
        assert d < tol, (c, v, d)
    # The run did touch the wall.
    assert np.abs(r["slave.contact.force[1]"]).max() > 5.0
    assert r["slave.contact.penetration"].max() > 0.0
