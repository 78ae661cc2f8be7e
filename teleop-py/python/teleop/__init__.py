"""DOB 4-channel bilateral teleoperation from Python.

``run(scenario)`` runs a scenario -- TOML text, a path to a ``.toml`` file, or a dict of the
same tables (``scenarios/paper.toml`` documents every key) -- in the Rust simulator with the
GIL released, and returns a :class:`Run`: the trajectory as numpy arrays (one per CSV column
of ``teleop run``, named like the FMU's variables) and the summary as a dict (the content of
``summary.json``).

``python -m teleop.sweep SWEEP.toml`` runs a sweep on ``dask.distributed`` (see
:mod:`teleop.sweep`).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Union

import numpy as np

from . import _native
from ._native import COLUMNS, Journal, SimulationError, SweepSpec

__all__ = ["COLUMNS", "Journal", "Run", "SimulationError", "SweepSpec", "run"]


@dataclass(frozen=True)
class Run:
    """One finished run."""

    #: Column name -> 1-D float64 array over the recorded samples (``time`` first).
    trajectory: Dict[str, np.ndarray]
    #: The run summary (error statistics, decay rate, theorem report, wall time).
    summary: Dict[str, Any]


def run(scenario: Union[str, os.PathLike, Mapping[str, Any]]) -> Run:
    """Runs ``scenario`` (TOML text, a ``.toml`` path, or a dict of the scenario's tables).

    Raises ``ValueError`` for an invalid scenario (the message names the key or field) and
    :class:`SimulationError` when the run stops early (diverged, singular pose).
    """
    if isinstance(scenario, Mapping):
        text, fmt = json.dumps(scenario), "json"
    elif isinstance(scenario, os.PathLike) or (
        isinstance(scenario, str) and scenario.endswith(".toml") and "\n" not in scenario
    ):
        with open(scenario, encoding="utf-8") as f:
            text, fmt = f.read(), "toml"
    else:
        text, fmt = str(scenario), "toml"
    columns, data, rows, summary = _native.run_scenario(text, fmt)
    table = np.frombuffer(data, dtype="<f8").reshape(rows, len(columns))
    trajectory = {name: table[:, i].copy() for i, name in enumerate(columns)}
    return Run(trajectory=trajectory, summary=json.loads(summary))
