"""The packaged three-link controller FMU `dob_teleop_3link` under fmpy: validation, the FMI 2.0
XSD, the GUID rule, a simulate_fmu run at the start values against values derived by hand, and
the low-level API's FMU states."""

import hashlib
import os
import re
import shutil
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from lxml import etree

from conftest import fmu_path


@pytest.fixture(scope="module")
def fmu3() -> str:
    path = fmu_path().with_name("dob_teleop_3link.fmu")
    if not path.is_file():
        pytest.fail(f"{path} is missing: build it with `cargo xtask package` (scripts/test does)")
    return str(path)


def test_fmpy_validation_reports_no_problem(fmu3):
    assert validate_fmu(fmu3) == []


def test_model_description_validates_against_the_fmi2_xsd(fmu3):
    xsd = os.path.join(os.path.dirname(fmpy.__file__), "schema", "fmi2", "fmi2ModelDescription.xsd")
    schema = etree.XMLSchema(etree.parse(xsd))
    with zipfile.ZipFile(fmu3) as z:
        doc = etree.fromstring(z.read("modelDescription.xml"))
    schema.assertValid(doc)
    assert doc.find("CoSimulation").get("modelIdentifier") == "dob_teleop_3link"


def test_guid_is_the_sha256_of_the_description_without_it(fmu3):
    with zipfile.ZipFile(fmu3) as z:
        xml = z.read("modelDescription.xml").decode("utf-8")
    guid = re.search(r'guid="([^"]*)"', xml).group(1)
    canonical = xml.replace(f'guid="{guid}"', 'guid=""', 1)
    h = hashlib.sha256(canonical.encode("utf-8")).hexdigest()[:32]
    assert guid == "{%s-%s-%s-%s-%s}" % (h[:8], h[8:12], h[12:16], h[16:20], h[20:])


def test_structured_names_and_counts(fmu3):
    md = read_model_description(fmu3)
    names = [v.name for v in md.modelVariables]
    count = lambda c: sum(v.causality == c for v in md.modelVariables)
    assert (count("input"), count("output"), count("calculatedParameter")) == (36, 27, 22)
    for n in ["master.x[3]", "slave.fe[3]", "master.f[3]", "gains.Kmv[3,3]",
              "theorem.Kp[3,3]", "master.nominal.link[3].inertia"]:
        assert n in names, n


def test_error_outputs_at_the_start_values_are_the_pose_differences(fmu3):
    """At the start values both arms rest in their documented poses: error.dx is the difference
    of the tips' forward kinematics (by hand: tip = sum l_i (cos theta_i, sin theta_i), phi =
    theta_3, with the true links 0.5, 0.5, 0.3 m of the three-link family's defaults on both sides), and the
    observers start at zero."""
    deg = np.pi / 180
    def tip(lengths, q):
        th = np.cumsum(q)
        return np.array([np.dot(lengths, np.cos(th)), np.dot(lengths, np.sin(th)), th[-1]])
    xm = tip([0.5, 0.5, 0.3], np.array([30, 135, -75]) * deg)
    xs = tip([0.5, 0.5, 0.3], np.array([0, 90, 15]) * deg)
    out = ["error.dx[1]", "error.dx[2]", "error.dx[3]", "master.dHat[3]", "slave.dHat[3]"]
    res = simulate_fmu(fmu3, start_time=0.0, stop_time=0.01, output_interval=1e-3, output=out)
    assert len(res) == 11
    # At t = 0 (after initialization): a few ulps of the O(1) positions.
    np.testing.assert_allclose([res[n][0] for n in out[:3]], xm - xs, rtol=0, atol=1e-14)
    assert res["master.dHat[3]"][0] == 0.0 and res["slave.dHat[3]"][0] == 0.0
    # The held inputs keep error.dx; the phi channel's observer moves (15 degrees apart).
    np.testing.assert_allclose(res["error.dx[3]"], (xm - xs)[2], rtol=0, atol=1e-14)
    assert np.all(np.isfinite(res["slave.dHat[3]"])) and abs(res["slave.dHat[3]"][-1]) > 0


def test_fmu_state_and_serialization_round_trips_are_exact(fmu3):
    md = read_model_description(fmu3)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    unzipdir = fmpy.extract(fmu3)
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="state3")
    try:
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        dt = 1e-3
        fh = [vrs[f"master.fh[{i}]"] for i in (1, 2, 3)]

        def run(k0, n):
            rows = []
            for k in range(k0, k0 + n):
                s.setReal(fh, [np.sin(k * dt), 2.0 * np.cos(k * dt), 0.3])
                rows.append(s.getReal(outs))
                s.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
            return np.array(rows)

        run(0, 100)
        state = s.getFMUstate()
        blob = s.serializeFMUstate(state)
        first = run(100, 50)
        s.setFMUstate(state)
        again = run(100, 50)
        assert np.array_equal(first.view(np.uint64), again.view(np.uint64))
        restored = s.deSerializeFMUstate(blob)
        assert bytes(s.serializeFMUstate(restored)) == bytes(blob)
        s.setFMUstate(restored)
        third = run(100, 50)
        assert np.array_equal(first.view(np.uint64), third.view(np.uint64))
        s.freeFMUstate(state)
        s.freeFMUstate(restored)
        s.terminate()
    finally:
        s.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)
