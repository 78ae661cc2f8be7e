"""The three FMUs of the paper's system connected with no parameter set: every FMU runs its
start values and the DefaultExperiment's 1 ms step, as a host does that loads the SSP without
naming its parameter set (Ecos unless `init(parameter_set=...)` names it).

The start values are the paper's Section IV study (arms, friction, hand, environment, gains)
with 20 Hz `zoh_state` filters on the measured accelerations and forces, the stability map's
choice at 1 ms (docs/src/fmi/hosts.md, "Defaults"). So each host's run must

- equal `teleop run-fmus --coupling <host's>` of `scenarios/paper-sampled.toml` (the sampled
  paper scenario with those filters written out, exported with its full parameter sets: an
  independent route to the same values) to 1e-9 m;
- stay bounded for 10 s: final |Δx| < 1e-2 m. The stable runs of the map's 1 ms row end within
  2.0e-3 m of each other in every coupling (max ‖Δx‖ after 5 s: 1.7e-3 to 2.3e-3 m for 5 to
  40 Hz), the unfiltered ones diverge within 0.012 s and the unfiltered defaults ended at
  Δx = (0.69, 0.46) m in Ecos: 1e-2 m is five times the stable error and far below a diverged
  one;
- keep the observers' advantage: with only `observer.enabled = false` set (one parameter), the
  error after 5 s stays above 0.1 m (the conventional scheme's offset, 0.16 m in the map) while
  with the observers it is at least 10x smaller.
"""

import subprocess
import zipfile

import numpy as np
import pytest
from lxml import etree

import ssp_hosts
from test_dask_sweep import teleop_binary
from conftest import ROOT
from test_ssp_hosts import COUPLING, OUTPUTS, STEP, STOP, dx, run_fmus

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"


def without_parameters(ssp, out, controller=None):
    """A copy of the package whose components bind no parameter set, except, with
    `controller` = {name: "true"|"false"}, a set named `scenario` of those Booleans only."""
    with zipfile.ZipFile(ssp) as zin:
        ssd = etree.fromstring(zin.read("SystemStructure.ssd"))
        for b in ssd.iter(f"{{{SSD}}}ParameterBindings"):
            b.getparent().remove(b)
        files = {i.filename: zin.read(i.filename) for i in zin.infolist()}
    files = {n: d for n, d in files.items() if not n.endswith(".ssv")}
    if controller:
        (comp,) = [c for c in ssd.iter(f"{{{SSD}}}Component") if c.get("name") == "controller"]
        bindings = etree.Element(f"{{{SSD}}}ParameterBindings")
        etree.SubElement(
            bindings,
            f"{{{SSD}}}ParameterBinding",
            type="application/x-ssp-parameter-set",
            source="resources/controller.ssv",
        )
        comp.append(bindings)
        pset = etree.Element(f"{{{SSV}}}ParameterSet", nsmap={"ssv": SSV}, version="1.0", name="scenario")
        params = etree.SubElement(pset, f"{{{SSV}}}Parameters")
        for name, value in controller.items():
            p = etree.SubElement(params, f"{{{SSV}}}Parameter", name=name)
            etree.SubElement(p, f"{{{SSV}}}Boolean", value=value)
        files["resources/controller.ssv"] = etree.tostring(pset, xml_declaration=True, encoding="UTF-8")
    files["SystemStructure.ssd"] = etree.tostring(ssd, xml_declaration=True, encoding="UTF-8")
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            z.writestr(name, data)
    return out


@pytest.fixture(scope="module")
def packages(tmp_path_factory):
    """{"with"|"without": (bare ssp, scenario file of the independent route)}."""
    d = tmp_path_factory.mktemp("defaults")
    out = {}
    text = (ROOT / "scenarios" / "paper-sampled.toml").read_text()
    assert "observer = true" in text
    for key, observer in (("with", "true"), ("without", "false")):
        scenario = d / f"{key}.toml"
        scenario.write_text(text.replace("observer = true", f"observer = {observer}", 1))
        full = d / f"{key}-full.ssp"
        p = subprocess.run(
            [str(teleop_binary()), "export-ssp", str(scenario), "--out", str(full)], capture_output=True, text=True
        )
        assert p.returncode == 0, p.stderr
        switches = None if key == "with" else {"observer.enabled": "false"}
        out[key] = (without_parameters(full, d / f"{key}.ssp", switches), scenario)
    # The bare package really binds nothing: every component runs its start values.
    with zipfile.ZipFile(out["with"][0]) as z:
        assert not [n for n in z.namelist() if n.endswith(".ssv")]
        assert b"ParameterBinding" not in z.read("SystemStructure.ssd")
    return out


def run(host, ssp, workdir, named):
    if host == "container":
        return ssp_hosts.run_container(ssp, STOP, STEP, OUTPUTS, workdir)
    if host == "ecos":
        return ssp_hosts.run_ecos(ssp, STOP, STEP, OUTPUTS, parameter_set="scenario" if named else None)
    return ssp_hosts.run_libcosim(ssp, STOP, STEP, OUTPUTS, workdir)


@pytest.mark.parametrize("host", ["container", "ecos", "libcosim"])
def test_the_start_values_alone_run_the_papers_study_stably(host, packages, tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # Ecos leaves the unpacked SSP there
    late_error = {}
    for key, (ssp, scenario) in packages.items():
        r = run(host, ssp, tmp_path, named=key == "without")
        t, e = r["time"], dx(r)
        assert len(t) == int(round(STOP / STEP)) + 1
        assert np.all(np.isfinite(e)) and np.ptp(e[:, 0]) > 1e-3, "the run must have moved"
        mine = run_fmus(scenario, COUPLING[host], tmp_path / f"own-{key}")
        hosts = np.stack([r[f"{c}.{v}"] for c, v in OUTPUTS], axis=1)
        # The same FMUs, the same values by two routes, the same coupling (test_ssp_hosts.py).
        agree = np.abs(hosts - mine).max()
        norm = np.linalg.norm(e, axis=1)
        late = t >= 5.0 - 1e-9
        late_error[key] = (norm[late].max(), norm[late].min())
        print(
            f"{host}, {key} observers, no parameter set: final |dx| = {norm[-1]:.3e} m, after 5 s "
            f"max {norm[late].max():.3e} m, min {norm[late].min():.3e} m; "
            f"max |x - x(run-fmus)| = {agree:.1e} m"
        )
        assert agree < 1e-9, agree
        if key == "with":
            assert norm[-1] < 1e-2, norm[-1]
    assert late_error["without"][0] < 1.0, "bounded without the observers too"
    assert late_error["without"][1] > 0.1
    assert 10 * late_error["with"][0] <= late_error["without"][1]
