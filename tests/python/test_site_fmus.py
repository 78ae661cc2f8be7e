"""The packaged plant site FMUs (master_site, slave_site, their rapier variants
master_site_rapier, slave_site_rapier, and the three-link master_site_3link,
slave_site_3link, master_site_rapier_3link, slave_site_rapier_3link) under fmpy 0.3.32:
validation, the FMI 2.0 XSD, and a short simulate_fmu
run of a free falling slave checked against physics: on the analytic sites (two and three
links) energy is never gained (friction only dissipates); on rapier the energy error against
the exact trajectory is first order in the step."""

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


SITES = [
    "master_site",
    "slave_site",
    "master_site_rapier",
    "slave_site_rapier",
    "master_site_3link",
    "slave_site_3link",
    "master_site_rapier_3link",
    "slave_site_rapier_3link",
]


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


def free_fall(name, **start):
    """energy at 10 ms samples over 0.5 s of the free slave (EnvironmentKind item 4, no
    command: only gravity and friction act)."""
    result = simulate_fmu(
        site(name),
        stop_time=0.5,
        output_interval=1e-2,
        start_values={"environment.kind": 4, **start},
        output=["energy"],
    )
    return result["energy"]


@pytest.mark.parametrize("name", ["slave_site", "slave_site_3link"])
def test_the_analytic_slave_without_environment_loses_energy_to_friction(name):
    # Only gravity and friction act, so the mechanical energy can only decrease. RK4 at
    # 1e-4 s: a local error of O(h^5) per step, ~1e-9 J over the run at these speeds, so
    # between samples 10 ms apart the energy may not rise by more than 1e-6 J.
    e = free_fall(name)
    assert np.all(np.diff(e) <= 1e-6)
    assert e[-1] < e[0] - 1e-3, "the arm falls and friction dissipates"


@pytest.mark.parametrize("side", ["master", "slave"])
def test_the_three_link_sites_have_three_components(side):
    # Structured names with three components and the units of the phi axis, read back by
    # fmpy from the packaged description.
    md = fmpy.read_model_description(site(f"{side}_site_3link"))
    v = {sv.name: sv for sv in md.modelVariables}
    force = "fh" if side == "master" else "fe"
    for name in ["f", "tau", "q", "x", "xdd", force]:
        assert f"{name}[3]" in v and f"{name}[4]" not in v, name
    assert v["x[3]"].unit == "rad" and v["x[1]"].unit == "m"
    assert v[f"{force}[3]"].unit == "N.m" and v["f[3]"].unit == "N.m"
    assert [v[f"tau[{i}]"].valueReference for i in (1, 2, 3)] == [3, 4, 5]
    assert "arm.link[3].inertia" in v and "arm.m1" not in v


def test_the_rapier_slave_energy_converges_at_first_order_to_the_exact_one():
    # Rapier integrates the multibody with symplectic Euler at the velocity level: per step
    # h, v+ = v + h A^-1 (tau(q, v) - c(q, v)) with A = M(q) + h D (the friction slope D
    # implicit, the rest of the Stribeck torque and gravity evaluated at the step's start),
    # then q+ = q + h v+. Over a step the friction and gravity torques of the start state
    # act along the displacement h v+ of the end velocity, so the work they do differs from
    # the exact integral by O(h^2) per step, of either sign; at a velocity reversal the
    # explicit Coulomb part even does positive work. The energy balance therefore holds only
    # to O(h) over a fixed time, and no fixed bound on a rise between samples follows from
    # it. What does follow: the energy error against the exact trajectory (the analytic
    # site: RK4, error ~1e-9 J, negligible here) is first order in h, so halving
    # integrator.step halves it. Ratio 2 up to the O(h^2) term: 1.6-2.5 allows a second-order
    # part of up to a quarter of the first-order one at h = 1e-4 s.
    exact = free_fall("slave_site")
    err = {}
    for h in (1e-4, 5e-5):
        e = free_fall("slave_site_rapier", **{"integrator.step": h})
        assert e[-1] < e[0] - 1e-3, "the arm falls and friction dissipates"
        err[h] = np.abs(e - exact).max()
    ratio = err[1e-4] / err[5e-5]
    print(f"rapier free fall: max |E - E_exact| = {err[1e-4]:.3e} J (h = 1e-4 s), "
          f"{err[5e-5]:.3e} J (h = 5e-5 s), ratio {ratio:.3f}")
    assert 1.6 <= ratio <= 2.5, ratio
    # And it is small against the energy the run dissipates.
    assert err[1e-4] < 0.1 * (exact[0] - exact[-1])
