"""`simulate`: one f64 reference run with its trace, as ``quadtune-gpu simulate``."""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass
from typing import Any, Optional, Union

import numpy as np

from . import _quadtune
from ._util import ConfigLike, SetLike, config_source, overrides, vehicle_arg

AXES = ("x", "y", "z", "phi", "theta", "psi")
REFERENCE_NAMES = ("x_ref", "y_ref", "alt_ref", "psi_ref", "phi_ref", "theta_ref")
CONTROL_NAMES = ("u_x", "u_y", "u_z", "u_phi", "u_theta", "u_psi")


@dataclass(frozen=True)
class Trace:
    """One run: its samples (``simulate --csv``) and its figures (``simulate --json``).

    Attributes:
        time: (T,) s.
        state: (T, 12) eq. 3's state (names in ``state_names``; z down).
        reference: (T, 6) x, y, altitude and psi references, then phi_de, theta_de.
        control: (T, 6) u_x, u_y, u_z, u_phi, u_theta, u_psi.
        error: (T, 6) the tracking errors the controllers see.
        summary: the JSON object of ``simulate --json`` (controller, scenario, dt,
            horizon, opi, diverged, steps, per-axis ITAE/USQR/OPI and step-response figures (rise,
            settling, overshoot, peaks, tracking errors, largest control; docs/guide.md),
            oscillation, rotor saturation, costs_from).
        config_toml: the resolved configuration.
    """

    time: np.ndarray
    state: np.ndarray
    reference: np.ndarray
    control: np.ndarray
    error: np.ndarray
    state_names: tuple
    summary: dict
    config_toml: str

    @property
    def opi(self) -> float:
        return self.summary["opi"]

    @property
    def diverged(self) -> bool:
        return self.summary["diverged"]

    @property
    def itae(self) -> np.ndarray:
        """(6,) per axis."""
        return np.array([self.summary["axes"][a]["itae"] for a in AXES])

    @property
    def usqr(self) -> np.ndarray:
        """(6,) per axis."""
        return np.array([self.summary["axes"][a]["usqr"] for a in AXES])

    @property
    def characteristics(self) -> dict:
        """The step-response characteristics of ``simulate --json`` as (6,) arrays per
        axis (x, y, z, phi, theta, psi; NaN where a figure is null): rise_s, settling_s
        (also as settle_s, the same array), overshoot_pct, undershoot_pct, peak, peak_s,
        final_error, max_error, rms_error, max_control; and saturated_fraction (a float,
        NaN with the rotor limits off)."""
        keys = ("rise_s", "settling_s", "settle_s", "overshoot_pct", "undershoot_pct", "peak",
                "peak_s", "final_error", "max_error", "rms_error", "max_control")
        axes = self.summary["axes"]
        out = {
            k: np.array([np.nan if axes[a].get(k) is None else axes[a][k] for a in AXES])
            for k in keys
        }
        sat = self.summary.get("saturated_fraction")
        out["saturated_fraction"] = np.nan if sat is None else float(sat)
        return out

    def columns(self) -> dict:
        """The trace as ``simulate --csv``'s named columns."""
        cols = {"t": self.time}
        for i, n in enumerate(self.state_names):
            cols[n] = self.state[:, i]
        for i, n in enumerate(REFERENCE_NAMES):
            cols[n] = self.reference[:, i]
        for i, n in enumerate(CONTROL_NAMES):
            cols[n] = self.control[:, i]
        return cols


def simulate(
    gains: Union[None, str, "os.PathLike[str]", Any] = None,
    config: ConfigLike = None,
    *,
    scenario: Optional[str] = None,
    dt: Optional[float] = None,
    horizon: Optional[float] = None,
    set: SetLike = None,
    backend: str = "reference",
    vehicle: Optional[str] = None,
) -> Trace:
    """Simulates one controller on one scenario in f64 and records its trace.

    Args:
        gains: None (the config's [gains]), a gains file (e.g. ``best-gains.toml``), or a
            gene vector of the config's ``[tune]`` genes (``Problem.x0``'s layout).
        config: a path (of a file that exists), TOML text, or None for
            ``configs/paper-nlpid.toml`` (as ``quadtune-gpu simulate``).
        scenario: ``step``, ``circle``, ``helix``, ``square``, ... (``sim.scenario``).
        dt, horizon: ``sim.dt`` and ``sim.horizon`` (applied before ``set``, as the CLI's
            ``--dt`` and ``--horizon``).
        set: dotted overrides like ``--set``.
        backend: where the costs come from (``reference``: this f64 run; ``cpu``, ``gpu``
            or ``auto`` as ``simulate --backend``). The trace is always the f64 run's.
            ``auto`` on the CPU warns (RuntimeWarning) with the reason.
        vehicle: a preset (``paper``, ``crazyflie``, ``450``) or a vehicle file, laid over
            the configuration before everything else (as ``--vehicle``).
    """
    path, text = config_source(config)
    gains_file = None
    genes = None
    if isinstance(gains, (str, os.PathLike)):
        gains_file = os.fspath(gains)
    elif gains is not None:
        genes = np.ascontiguousarray(np.asarray(gains, dtype=np.float64))
        if genes.ndim != 1:
            raise ValueError(
                f"gains has shape {genes.shape}: expected one gene vector (n,)"
            )
    d = _quadtune.simulate(
        path,
        text,
        overrides(set),
        gains_file,
        genes,
        scenario,
        None if dt is None else float(dt),
        None if horizon is None else float(horizon),
        backend,
        vehicle_arg(vehicle),
    )
    if d["note"] is not None:
        # As the CLI's note: auto runs on the CPU, and why.
        warnings.warn(d["note"], RuntimeWarning, stacklevel=2)
    return Trace(
        time=d["time"],
        state=d["state"],
        reference=d["reference"],
        control=d["control"],
        error=d["error"],
        state_names=tuple(d["state_names"]),
        summary=json.loads(d["json"]),
        config_toml=d["config_toml"],
    )
