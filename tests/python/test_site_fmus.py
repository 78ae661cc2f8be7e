"""The packaged plant site FMUs (master_site, slave_site) under fmpy 0.3.32: validation, the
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


@pytest.mark.parametrize("name", ["master_site", "slave_site"])
def test_fmpy_validation_reports_no_problem(name):
    assert validate_fmu(site(name)) == []


@pytest.mark.parametrize("name", ["master_site", "slave_site"])
def test_model_description_validates_against_the_fmi2_xsd(name):
    xsd = os.path.join(os.path.dirname(fmpy.__file__), "schema", "fmi2", "fmi2ModelDescription.xsd")
    schema = etree.XMLSchema(etree.parse(xsd))
    with zipfile.ZipFile(site(name)) as z:
        doc = etree.fromstring(z.read("modelDescription.xml"))
    schema.assertValid(doc)


def test_a_slave_without_environment_loses_energy_to_friction():
    # Free space (EnvironmentKind item 4), no command: only gravity and friction act, so the
    # mechanical energy can only decrease (friction dissipates; RK4 at 1e-4 s adds ~1e-9 J).
    result = simulate_fmu(
        site("slave_site"),
        stop_time=0.5,
        output_interval=1e-2,
        start_values={"environment.kind": 4},
        output=["energy", "q[1]"],
    )
    e = result["energy"]
    assert np.all(np.diff(e) <= 1e-6)
    assert e[-1] < e[0] - 1e-3, "the arm falls and friction dissipates"
