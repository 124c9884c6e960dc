"""Time integration of the impact module: kick-drift-kick leapfrog with the step (2.62)-(2.63).

The integrator is separate from the physics (:class:`~meshless_plugin.impact.scheme.TLSPHScheme`):
it advances velocities and displacements and asks the scheme for stresses and forces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .scheme import TLSPHScheme
from .state import FIELD_NAMES

__all__ = ["LeapfrogIntegrator", "EnergyBalance", "NonFiniteStateError", "kick_drift",
           "kick_and_bounds", "all_finite"]


@numba.njit(cache=True, parallel=True, error_model="numpy")
def all_finite(a):
    """True when every entry of the C-contiguous array ``a`` is finite (one parallel pass, no
    temporary; ``x - x == 0`` is false exactly for NaN and +-inf). Not fastmath: fastmath would
    let the compiler assume the NaNs away."""
    flat = a.reshape(-1)
    bad = 0
    for i in numba.prange(flat.size):
        x = flat[i]
        if not (x - x == 0.0):
            bad += 1
    return bad == 0


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def kick_drift(dt, dim, v, a, u):
    """First half of the leapfrog step (2.53)-(2.54): ``v += dt/2 a``, ``u += dt v``."""
    half = 0.5 * dt
    for i in numba.prange(v.shape[0]):
        for d in range(dim):
            vi = v[i, d] + half * a[i, d]
            v[i, d] = vi
            u[i, d] += dt * vi


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def kick_and_bounds(dt, dim, v, a, h, dt_loc, nthreads):
    """Second half-kick ``v += dt/2 a`` (skipped for ``dt = 0``) and the bounds of the next
    step (2.62)-(2.63): returns ``(min_I dt_loc_I, min_I sqrt(h_I / |a_I|))`` (``inf`` when no
    particle accelerates)."""
    n = v.shape[0]
    half = 0.5 * dt
    nchunk = 8 * nthreads
    size = (n + nchunk - 1) // nchunk
    lo_c = np.full(nchunk, np.inf)
    lo_a = np.full(nchunk, np.inf)
    for ch in numba.prange(nchunk):
        mc = np.inf
        ma = np.inf
        for i in range(ch * size, min(n, (ch + 1) * size)):
            a2 = 0.0
            for d in range(dim):
                ad = a[i, d]
                a2 += ad * ad
                if dt != 0.0:
                    v[i, d] += half * ad
            if a2 > 0.0:
                r = h[i] / math.sqrt(a2)
                if r < ma:
                    ma = r
            if dt_loc[i] < mc:
                mc = dt_loc[i]
        lo_c[ch] = mc
        lo_a[ch] = ma
    return lo_c.min(), math.sqrt(lo_a.min())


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

    def guard(self, *names: str) -> None:
        """Raise :class:`NonFiniteStateError` (through :meth:`check_finite`, which names the
        particles and fields) if one of the state arrays ``names`` holds a non-finite value, or
        if the step ``dt`` is not a positive finite number. Cheap: one parallel reduction per
        array. :meth:`step` calls it after the drift (before the stress and the contact search)
        and after the forces, so no non-finite position reaches a search or an output."""
        st = self.scheme.state
        if not (0.0 < self.dt < math.inf):
            raise NonFiniteStateError(
                f"non-finite state at step {st.step} (t = {st.t:.6g} s): the time step is "
                f"{self.dt!r} (not a positive finite number)", np.zeros(0, np.int64), ["dt"])
        for name in names:
            if not all_finite(getattr(st, name)):
                self.check_finite()  # names particles and fields of FIELD_NAMES
                bad = np.flatnonzero(~np.isfinite(getattr(st, name).reshape(st.n, -1)).all(axis=1))
                raise NonFiniteStateError(
                    f"non-finite state at step {st.step} (t = {st.t:.6g} s): field {name} at "
                    f"{bad.size} particle(s), first {bad[:10].tolist()}", bad, [name])

    def step(self) -> float:
        """Advance one step; returns the step size used. Every step is guarded (:meth:`guard`):
        the positions and velocities after the drift, before the stress update and the
        neighbour/contact searches, and the stress, accelerations and velocities at the end."""
        sc = self.scheme
        st = sc.state
        dt = self.dt
        self.guard()
        kick_drift(dt, st.dim, st.v, st.a, st.u)
        self.guard("u", "v")
        sc.compute_stress(dt)
        self.guard("sigma", "p")
        sc.compute_forces(st.step + 1)
        bounds = kick_and_bounds(dt, st.dim, st.v, st.a, st.h, sc.dt_loc, numba.get_num_threads())
        self.guard("v", "a")
        st.t += dt
        st.step += 1
        self.dt = min(sc.stable_dt(bounds), 1.1 * dt, self.dt_max)
        return dt

    def run_until(self, t_end: float) -> float:
        """Step until ``t >= t_end``; returns the largest relative drift ``|E - E_0| / E_0`` of the
        total energy (2.53)-(2.54) over the steps taken."""
        E0 = self.energy().total
        drift = 0.0
        while self.scheme.state.t < t_end:
            self.step()
            drift = max(drift, abs(self.energy().total - E0) / E0)
        return drift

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
