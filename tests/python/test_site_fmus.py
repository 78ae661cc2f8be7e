"""The packaged plant site FMUs (master_site, slave_site and their rapier variants
master_site_rapier, slave_site_rapier) under fmpy 0.3.32: validation, the
FMI 2.0 XSD, and a short simulate_fmu run whose result is checked against physics (a free
arm under gravity only falls: energy is conserved up to friction losses, never gained)."""

import os
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu
from lxml import etree

from conftest import fmu_path


def site(name):
    path = fmu_path().parent / f"{name}.fmu"
    if not path.is_file():
        pytest.fail(f"{path} is missing: build it with `cargo xtask package` (scripts/test does)")
    return str(path)


SITES = ["master_site", "slave_site", "master_site_rapier", "slave_site_rapier"]


@pytest.mark.parametrize("name", SITES)
def test_fmpy_validation_reports_no_problem(name):
    assert validate_fmu(site(name)) == []


@pytest.mark.parametrize("name", SITES)
def test_model_description_validates_against_the_fmi2_xsd(name):
    xsd = os.path.join(os.path.dirname(fmpy.__file__), "schema", "fmi2", "fmi2ModelDescription.xsd")
    schema = etree.XMLSchema(etree.parse(xsd))
    with zipfile.ZipFile(site(name)) as z:
        doc = etree.fromstring(z.read("modelDescription.xml"))
    schema.assertValid(doc)


@pytest.mark.parametrize("name, gain", [("slave_site", 1e-6), ("slave_site_rapier", 1e-6)])
def test_a_slave_without_environment_loses_energy_to_friction(name, gain):
    # Free space (EnvironmentKind item 4), no command: only gravity and friction act, so the
    # mechanical energy can only decrease (friction dissipates; RK4 at 1e-4 s adds ~1e-9 J;
    # rapier's semi-implicit Euler with the friction slope in its implicit damping dissipates
    # more than the model, never less: between samples 10 ms apart the energy may not rise).
    result = simulate_fmu(
        site(name),
        stop_time=0.5,
        output_interval=1e-2,
        start_values={"environment.kind": 4},
        output=["energy", "q[1]"],
    )
    e = result["energy"]
    assert np.all(np.diff(e) <= gain)
    assert e[-1] < e[0] - 1e-3, "the arm falls and friction dissipates"
