"""The packaged FMU under fmpy 0.3.32: validation, XSD, simulate_fmu against an independent
numpy implementation of the laws, and the low-level API (FMU states, directional
derivatives)."""

import os
import shutil

import numpy as np
import pytest
from lxml import etree
import zipfile

import fmpy
from fmpy import simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from dob_reference import Controller, INPUT_NAMES, OUTPUT_NAMES, inputs_at


def test_fmpy_validation_reports_no_problem(fmu):
    assert validate_fmu(fmu) == []


def test_model_description_validates_against_the_fmi2_xsd(fmu):
    xsd = os.path.join(os.path.dirname(fmpy.__file__), "schema", "fmi2", "fmi2ModelDescription.xsd")
    schema = etree.XMLSchema(etree.parse(xsd))
    with zipfile.ZipFile(fmu) as z:
        doc = etree.fromstring(z.read("modelDescription.xml"))
    schema.assertValid(doc)
    assert doc.get("fmiVersion") == "2.0"


def expected_outputs(times, table, acc_hz=0.0, force_hz=0.0):
    """What fmpy's CS loop records: y(t0) after initialization with u(t0); then for each step
    inputs u(t_k) are set, doStep(t_k, t_{k+1} - t_k), and y(t_{k+1}) is sampled before the next
    inputs are set, i.e. at the new state with the held inputs u(t_k)."""
    c = Controller(table[0], acc_hz, force_hz)
    rows = [c.evaluate(table[0])[0]]
    for k in range(len(times) - 1):
        c.step(table[k], times[k + 1] - times[k])
        rows.append(c.evaluate(table[k])[0])
    return np.array(rows)


@pytest.mark.parametrize("cutoff", [0.0, 20.0])
def test_simulate_fmu_matches_the_independent_numpy_controller(fmu, cutoff):
    dt, n = 1e-3, 1000
    times = np.arange(n + 1) * dt  # the same products k*dt fmpy forms for its grid
    table = inputs_at(times)
    signals = np.zeros(n + 1, dtype=[("time", np.float64)] + [(nm, np.float64) for nm in INPUT_NAMES])
    signals["time"] = times
    for j, nm in enumerate(INPUT_NAMES):
        signals[nm] = table[:, j]
    start = {"filter.accelerationCutoff": cutoff, "filter.forceCutoff": cutoff}
    res = simulate_fmu(fmu, start_time=0.0, stop_time=n * dt, output_interval=dt,
                       input=signals, output=OUTPUT_NAMES, start_values=start)
    assert len(res) == n + 1
    np.testing.assert_array_equal(res["time"], times)
    want = expected_outputs(times, table, cutoff, cutoff)
    got = np.column_stack([res[nm] for nm in OUTPUT_NAMES])
    # Two implementations of the same exact formulas: round-off only (matrix inverses of
    # condition ~10, 1000 observer steps), far below 1e-10 relative to the O(1-100) outputs.
    scale = np.maximum(1.0, np.abs(want))
    worst = np.max(np.abs(got - want) / scale)
    assert worst <= 1e-10, f"max relative difference {worst:.3e}"
    # The run is not trivial: the observers moved.
    assert np.max(np.abs(got[:, 4:6])) > 1e-3


def make_slave(fmu, model_description, name):
    unzipdir = fmpy.extract(fmu)
    slave = FMU2Slave(guid=model_description.guid, unzipDirectory=unzipdir,
                      modelIdentifier=model_description.coSimulation.modelIdentifier,
                      instanceName=name)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave, unzipdir


def test_fmu_state_and_serialization_round_trips_are_exact(fmu, model_description, vrs):
    s, unzipdir = make_slave(fmu, model_description, "state")
    try:
        ins = [vrs[n] for n in INPUT_NAMES]
        outs = [vrs[n] for n in OUTPUT_NAMES]
        dt = 1e-3

        def run(k0, n):
            rows = []
            for k in range(k0, k0 + n):
                s.setReal(ins, list(inputs_at(k * dt)))
                rows.append(s.getReal(outs))
                s.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
            return np.array(rows)

        # The FMU's time is t + h accumulated; fmpy passes k*dt, within the FMU's tolerance.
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


def test_directional_derivatives_equal_central_differences(fmu, model_description, vrs):
    s, unzipdir = make_slave(fmu, model_description, "directional")
    try:
        ins = [vrs[n] for n in INPUT_NAMES]
        outs = [vrs[n] for n in OUTPUT_NAMES]
        for k in range(20):
            s.setReal(ins, list(inputs_at(k * 1e-3)))
            s.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
        u = inputs_at(0.02)
        s.setReal(ins, list(u))
        y0 = np.array(s.getReal(outs))
        scale = max(1.0, np.max(np.abs(y0)))
        for j, known in enumerate(ins):
            dd = np.array(s.getDirectionalDerivative(outs, [known], [1.0]))
            delta = 1e-5 * max(1.0, abs(u[j]))
            up, dn = u.copy(), u.copy()
            up[j] += delta
            dn[j] -= delta
            s.setReal(ins, list(up))
            yp = np.array(s.getReal(outs))
            s.setReal(ins, list(dn))
            ym = np.array(s.getReal(outs))
            s.setReal(ins, list(u))
            fd = (yp - ym) / (2 * delta)
            # Relative 1e-6; absolute floor 1e3 x the round-off eps*|y|/delta of the quotient.
            tol = 1e-6 * np.maximum(np.abs(fd), np.abs(dd)) + 1e3 * np.finfo(float).eps * scale / delta
            bad = np.abs(dd - fd) > tol
            assert not bad.any(), (INPUT_NAMES[j], [OUTPUT_NAMES[r] for r in np.flatnonzero(bad)],
                                   dd[bad], fd[bad])
        s.terminate()
    finally:
        s.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)


def test_guid_is_the_sha256_of_the_description_without_it(fmu):
    """The GUID rule (docs/src/fmi/layer.md), recomputed with Python's hashlib from the packaged
    modelDescription.xml: SHA-256 of the text with guid="", first 16 bytes as 8-4-4-4-12 hex."""
    import hashlib
    import re

    with zipfile.ZipFile(fmu) as z:
        xml = z.read("modelDescription.xml").decode("utf-8")
    guid = re.search(r'guid="([^"]*)"', xml).group(1)
    canonical = xml.replace(f'guid="{guid}"', 'guid=""', 1)
    h = hashlib.sha256(canonical.encode("utf-8")).hexdigest()[:32]
    assert guid == "{%s-%s-%s-%s-%s}" % (h[:8], h[8:12], h[12:16], h[16:20], h[20:])
