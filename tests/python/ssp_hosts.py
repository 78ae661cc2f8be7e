"""Running the exported SSP of the teleoperation system in three FMI hosts.

Each runner returns {"time": t, "<comp>.<var>": values} with one row per communication point
from t = 0 (after initialization) to the stop time. Host quirks handled here
(docs/src/fmi/hosts.md):

- fmpy 0.3.32: `simulate_ssp` cannot run this system (every input is 0.0 in the first step:
  the controller sees q = 0, a singular pose), so the SSP is turned into fmpy's container FMU
  (`fmpy.container_fmu`), with three fixes: connection types "Real" -> "Float64" in
  resources/container.json, a ModelStructure, and `time` as the first variable; Enumeration
  parameters are exposed as Integer container parameters (the container drops a variable's
  declaredType), which the container sets on the FMU with fmi2SetInteger.
- Ecos (ecospy 0.7.2): parameter sets apply only when `init(parameter_set=...)` names them;
  FMU errors are ignored (results must be checked); the unpacked SSP leaks into TMPDIR;
  Enumeration values are not applied (test_ssp_enumerations.py; libcosim neither).
- libcosim (libcosimpy 0.0.6): the step must be given; the observer buffer must hold n + 1
  samples, read through the C function (the Python wrapper drops the last); an error during
  initialization aborts the process, so it runs in a subprocess (`python ssp_hosts.py`).
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import zipfile

import numpy as np

NS = 1_000_000_000


def read_structure(ssp):
    """Components (name, source), connections in document order, and each component's
    parameter values {name: (type, value)} from the package's .ssv files."""
    from lxml import etree

    ns = {
        "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
        "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    }
    with zipfile.ZipFile(ssp) as z:
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
        comps, params = [], {}
        for c in ssd.iterfind(".//ssd:Elements/ssd:Component", ns):
            comps.append((c.get("name"), c.get("source")))
            values = {}
            for b in c.iterfind(".//ssd:ParameterBinding", ns):
                doc = etree.fromstring(z.read(b.get("source")))
                for p in doc.iterfind(".//ssv:Parameter", ns):
                    (v,) = list(p)
                    values[p.get("name")] = (etree.QName(v).localname, v.get("value"))
            params[c.get("name")] = values
        conns = [
            (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
            for c in ssd.iterfind(".//ssd:Connections/ssd:Connection", ns)
        ]
    return comps, conns, params


def _value(ty, text):
    return {"Real": float, "Integer": int, "Boolean": lambda s: s == "true"}.get(ty, str)(text)


def container_fmu(ssp, out, step, stop, outputs):
    """fmpy's container FMU of the SSP: its components and connections in document order
    (sensors first: the container then adds no delay), the bound parameter values as the
    start values of exposed parameters, and `outputs` [(comp, var)] exposed."""
    from fmpy import read_model_description
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import (
        CoSimulation,
        DefaultExperiment,
        ModelDescription,
        ModelVariable,
        Unknown,
    )

    comps, conns, params = read_structure(ssp)
    work = pathlib.Path(tempfile.mkdtemp(prefix="teleop-container-"))
    try:
        with zipfile.ZipFile(ssp) as z:
            z.extractall(work / "ssp")
        mds = {n: read_model_description(str(work / "ssp" / s)) for n, s in comps}
        components = {
            n: Component(name=n, filename=work / "ssp" / s, modelDescription=mds[n]) for n, s in comps
        }
        var = {n: {v.name: v for v in mds[n].modelVariables} for n, _ in comps}
        # The container serves value reference 0 as its time: `time` must come first.
        model_vars = [ModelVariable(type="Real", variability="continuous", causality="independent", name="time")]
        mappings = {}

        def expose(comp, name, start=None):
            v = var[comp][name]
            # An Enumeration is exposed as an Integer container parameter: fmpy's container copies
            # a variable without its declaredType (an Enumeration without it is an invalid model
            # description), and the container sets the FMU's Enumeration through fmi2SetInteger
            # (FMI 2.0 accesses Enumerations as Integers), so the kind reaches the FMU.
            ty = "Integer" if v.type == "Enumeration" else v.type
            kw = dict(type=ty, variability=v.variability, causality=v.causality, name=f"{comp}.{name}")
            if v.causality == "parameter":
                kw.update(start=str(start), initial="exact")
            else:
                kw["initial"] = "calculated"
            mv = ModelVariable(**kw)
            model_vars.append(mv)
            mappings[mv] = [(components[comp], v)]

        for comp, name in outputs:
            expose(comp, name)
        for comp, values in params.items():
            for name, (ty, text) in values.items():
                expose(comp, name, text)
        md = ModelDescription(
            fmiVersion="2.0",
            modelName="teleoperation",
            instantiationToken="{teleoperation-container}",
            defaultExperiment=DefaultExperiment(startTime="0", stopTime=str(stop), stepSize=repr(step)),
            coSimulation=CoSimulation(fixedInternalStepSize=step),
            modelVariables=model_vars,
        )
        # fmpy writes no ModelStructure; every output may depend on anything.
        outs = [v for v in model_vars if v.causality == "output"]
        md.outputs = [Unknown(variable=v) for v in outs]
        md.initialUnknowns = [Unknown(variable=v) for v in outs]
        connections = [
            Connection(components[a], [var[a][b]], components[c], [var[c][d]]) for a, b, c, d in conns
        ]
        cfg = Configuration(
            parallelDoStep=False,  # True panics in the 0.3.32 binary ("not yet implemented")
            modelDescription=md,
            components=list(components.values()),
            connections=connections,
            variableMappings=mappings,
        )
        build = work / "build"  # create_container_fmu rmtree()s the folder it is given
        build.mkdir()
        create_container_fmu(cfg, build, pathlib.Path(out).resolve())
    finally:
        shutil.rmtree(work, ignore_errors=True)
    # fmpy 0.3.32 writes the connections' type as "Real"; the container binary wants "Float64".
    tmp = pathlib.Path(out).with_suffix(".tmp")
    with zipfile.ZipFile(out) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "resources/container.json":
                cfg = json.loads(data)
                for c in cfg["connections"]:
                    c["variableType"] = {"Real": "Float64"}.get(c["variableType"], c["variableType"])
                data = json.dumps(cfg).encode()
            zout.writestr(item, data)
    tmp.replace(out)
    return out


def run_container(ssp, stop, step, outputs, workdir):
    from fmpy import simulate_fmu

    fmu = container_fmu(ssp, pathlib.Path(workdir) / "container.fmu", step, stop, outputs)
    n = int(round(stop / step))
    # fmpy's loop accumulates the time (`time += step`): stop half a step beyond n h so that
    # exactly the n + 1 points 0, h, ..., n h are recorded (the first is after initialization).
    res = simulate_fmu(
        str(fmu),
        stop_time=(n + 0.5) * step,
        step_size=step,
        output_interval=step,
        output=[f"{c}.{v}" for c, v in outputs],
    )
    keep = res["time"] <= (n + 0.25) * step
    out = {"time": np.asarray(res["time"][keep])}
    for c, v in outputs:
        out[f"{c}.{v}"] = np.asarray(res[f"{c}.{v}"][keep])
    return out


def run_ecos(ssp, stop, step, outputs, parameter_set="scenario"):
    """`parameter_set=None` runs the FMUs' start values (Ecos applies no set unless named)."""
    from ecospy import EcosLib, EcosSimulation, SimulationListener

    EcosLib.set_log_level("warn")
    names = [f"{c}::{v}" for c, v in outputs]
    rows = []

    class Recorder(SimulationListener):
        def post(self, info):
            rows.append([info.time] + [sim.get_real(n) for n in names])

    with EcosSimulation(ssp_path=str(ssp), step_size=step) as sim:
        sim.add_listener("recorder", Recorder())
        if parameter_set is None:
            sim.init(start_time=0.0)
        else:
            sim.init(start_time=0.0, parameter_set=parameter_set)
        rows.insert(0, [0.0] + [sim.get_real(n) for n in names])
        sim.step(int(round(stop / step)))
        sim.terminate()
    data = np.array(rows)
    out = {"time": data[:, 0]}
    for i, (c, v) in enumerate(outputs):
        out[f"{c}.{v}"] = data[:, i + 1]
    return out


def _libcosim_here(ssp, stop, step, outputs):
    from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32

    from libcosimpy._internal import libcosimc, wrap_function
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    n = int(round(stop / step))
    ex = CosimExecution.from_ssp_file(str(ssp), int(round(step * NS)))
    obs = CosimObserver.create_time_series(buffer_size=n + 1)
    ex.add_observer(obs)
    refs = {}
    for c, v in outputs:
        si = ex.slave_index_from_instance_name(c)
        vr = next(x.reference for x in ex.slave_variables(si) if x.name.decode() == v)
        refs[(c, v)] = (si, vr)
        obs.start_time_series(si, vr, CosimVariableType.REAL)
    if not ex.step(n):
        from libcosimpy._internal import get_last_error_message

        raise RuntimeError(f"libcosim: {get_last_error_message()}")
    get = wrap_function(
        lib=libcosimc(),
        funcname="cosim_observer_slave_get_real_samples",
        argtypes=[
            POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t,
            c_double * (n + 1), c_int64 * (n + 1), c_int64 * (n + 1),
        ],
        restype=c_int64,
    )
    out = {}
    for (c, v), (si, vr) in refs.items():
        vals, steps, times = (c_double * (n + 1))(), (c_int64 * (n + 1))(), (c_int64 * (n + 1))()
        got = get(obs.ptr(), si, vr, 0, n + 1, vals, steps, times)
        if got != n + 1:
            raise RuntimeError(f"libcosim observer returned {got} samples of {c}.{v}, not {n + 1}")
        out[f"{c}.{v}"] = np.array(vals[:got])
        out["time"] = np.array(times[:got]) / NS
    return out


def run_libcosim(ssp, stop, step, outputs, workdir):
    """In a subprocess: libcosim aborts the process on an initialization error."""
    result = pathlib.Path(workdir) / "libcosim.npz"
    args = [sys.executable, __file__, str(ssp), repr(stop), repr(step), str(result)] + [
        f"{c}:{v}" for c, v in outputs
    ]
    p = subprocess.run(args, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"libcosim run failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    with np.load(result) as z:
        return {k: z[k] for k in z.files}


if __name__ == "__main__":
    ssp, stop, step, result = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
    outputs = [tuple(a.split(":", 1)) for a in sys.argv[5:]]
    np.savez(result, **_libcosim_here(ssp, stop, step, outputs))
