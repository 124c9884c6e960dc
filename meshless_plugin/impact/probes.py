"""Probe histories: back-surface velocity, gauge stress and the energy balance."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .integrator import LeapfrogIntegrator

__all__ = ["Probe", "BackSurfaceProbe", "GaugeProbe", "ProbeSet", "plateau"]


@dataclass
class Probe:
    """A named scalar recorded every ``every`` steps from a fixed set of particles."""

    name: str
    particles: npt.NDArray[np.int64]
    axis: int

    def value(self, it: LeapfrogIntegrator) -> float:  # pragma: no cover - abstract
        raise NotImplementedError


class BackSurfaceProbe(Probe):
    """Mean velocity component ``axis`` of the last particle layer of a body [m/s]."""

    def value(self, it: LeapfrogIntegrator) -> float:
        return float(it.scheme.state.v[self.particles, self.axis].mean())


class GaugeProbe(Probe):
    """Longitudinal stress ``-sigma_aa`` (compression positive) at a gauge point [Pa]."""

    def value(self, it: LeapfrogIntegrator) -> float:
        return float(-it.scheme.state.sigma[self.particles, self.axis, self.axis].mean())


@dataclass
class ProbeSet:
    """All probes of a run plus the energy balance, as growing lists."""

    probes: list[Probe]
    history: dict[str, list[float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in ["t", "step", "energy_kinetic", "energy_internal", "energy_contact",
                    "energy_total"] + [p.name for p in self.probes]:
            self.history.setdefault(key, [])

    def record(self, it: LeapfrogIntegrator) -> None:
        st = it.scheme.state
        E = it.energy()
        h = self.history
        h["t"].append(st.t)
        h["step"].append(st.step)
        h["energy_kinetic"].append(E.kinetic)
        h["energy_internal"].append(E.internal)
        h["energy_contact"].append(E.contact)
        h["energy_total"].append(E.total)
        for p in self.probes:
            h[p.name].append(p.value(it))

    def as_arrays(self) -> dict[str, npt.NDArray[np.float64]]:
        return {k: np.asarray(v, dtype=np.float64) for k, v in self.history.items()}


def plateau(t: npt.ArrayLike, y: npt.ArrayLike, level: float = 0.9) -> dict[str, Any]:
    """Peak, plateau (median over the window where ``y >= level * peak``) and arrival time
    (first ``y >= peak / 2``) of a pulse.

    Examples
    --------
    >>> t = np.linspace(0, 1, 101); y = np.where((t > 0.3) & (t < 0.7), 2.0, 0.0)
    >>> d = plateau(t, y); d["plateau"], round(d["arrival"], 2)
    (2.0, 0.31)
    """
    t = np.asarray(t, np.float64)
    y = np.asarray(y, np.float64)
    if y.size == 0 or not np.isfinite(y).any() or np.nanmax(y) <= 0:
        return {"peak": 0.0, "plateau": 0.0, "arrival": None, "window": None}
    peak = float(np.nanmax(y))
    i_arr = int(np.argmax(y >= 0.5 * peak))
    above = np.flatnonzero(y >= level * peak)
    lo, hi = above[0], above[-1]
    # the plateau is the first contiguous run above the level
    run_end = lo
    while run_end + 1 < y.size and y[run_end + 1] >= level * peak:
        run_end += 1
    seg = y[lo:run_end + 1]
    return {"peak": peak, "plateau": float(np.median(seg)), "arrival": float(t[i_arr]),
            "window": [float(t[lo]), float(t[run_end])], "last_above": float(t[hi])}
