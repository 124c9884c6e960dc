"""Time integration of the impact module: kick-drift-kick leapfrog with the step (2.62)-(2.63).

The integrator is separate from the physics (:class:`~meshless_plugin.impact.scheme.TLSPHScheme`):
it advances velocities and displacements and asks the scheme for stresses and forces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scheme import TLSPHScheme
from .state import FIELD_NAMES

__all__ = ["LeapfrogIntegrator", "EnergyBalance", "NonFiniteStateError"]


class NonFiniteStateError(RuntimeError):
    """The state went non-finite; ``particles`` and ``fields`` name what failed."""

    def __init__(self, message: str, particles: np.ndarray, fields: list[str]) -> None:
        super().__init__(message)
        self.particles = particles
        self.fields = fields


@dataclass
class EnergyBalance:
    """Kinetic, internal and contact (penalty) energy [J] (per unit thickness in 2D)."""

    kinetic: float
    internal: float
    contact: float

    @property
    def total(self) -> float:
        return self.kinetic + self.internal + self.contact


class LeapfrogIntegrator:
    """Kick-drift-kick leapfrog: ``v += dt/2 a; u += dt v; stress; forces; v += dt/2 a``.

    Parameters
    ----------
    scheme : TLSPHScheme
        A scheme after :meth:`~TLSPHScheme.setup`.
    dt_max : float, optional
        Upper bound on the step.
    """

    def __init__(self, scheme: TLSPHScheme, dt_max: float = np.inf) -> None:
        self.scheme = scheme
        self.dt_max = dt_max
        st = scheme.state
        scheme.compute_forces(st.step)
        self.dt = min(scheme.stable_dt(), dt_max)

    def step(self) -> float:
        """Advance one step; returns the step size used."""
        sc = self.scheme
        st = sc.state
        dt = self.dt
        st.v += 0.5 * dt * st.a
        st.u += dt * st.v
        sc.compute_stress(dt)
        sc.compute_forces(st.step + 1)
        st.v += 0.5 * dt * st.a
        st.t += dt
        st.step += 1
        self.dt = min(sc.stable_dt(), 1.1 * dt, self.dt_max)
        return dt

    def energy(self) -> EnergyBalance:
        """Energy balance (2.53)-(2.54) plus the penalty energy of contact."""
        st = self.scheme.state
        return EnergyBalance(st.kinetic_energy(), st.internal_energy(), self.scheme.contact_energy)

    def check_finite(self) -> None:
        """Raise :class:`NonFiniteStateError` naming the particles and fields that are not finite."""
        st = self.scheme.state
        bad_fields = []
        bad = np.zeros(st.n, bool)
        for name in FIELD_NAMES:
            arr = getattr(st, name)
            if arr.size == 0:
                continue
            ok = np.isfinite(arr.reshape(st.n, -1)).all(axis=1)
            if not ok.all():
                bad_fields.append(name)
                bad |= ~ok
        if bad_fields:
            idx = np.flatnonzero(bad)
            raise NonFiniteStateError(
                f"non-finite state at step {st.step} (t = {st.t:.6g} s): fields "
                f"{', '.join(bad_fields)} at {idx.size} particle(s), first {idx[:10].tolist()}",
                idx, bad_fields)
