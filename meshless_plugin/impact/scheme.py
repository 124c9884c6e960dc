"""The total-Lagrangian SPH scheme for solids: configuration and ordered groups of terms.

As in PySPH, :class:`TLSPHScheme` only says *what* is computed and in which order
(:meth:`TLSPHScheme.groups`); the time integration lives in
:mod:`~meshless_plugin.impact.integrator`.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numba
import numpy as np

from . import passes2d, passes3d, terms
from .bodies import Body
from .contact import ContactSearch
from .materials import PARAM_INDEX, Material, material_table
from .pairs import (ReferencePairs, StepPairs, SymmetryPlane, build_reference_pairs,
                    build_step_pairs, update_corrections)
from .state import ParticleState, create_state

__all__ = ["TLSPHScheme"]


class TLSPHScheme:
    """Total-Lagrangian SPH for elastic-plastic, damageable solids.

    Options (:meth:`configure`; unknown keys raise ``ValueError``):

    ``kernel`` ("cubic") kernel, Eq. (2.56); ``h_factor`` (1.3) ``h = h_factor * spacing``;
    ``corrected`` (True) corrected gradients (2.36); ``alpha_q`` (0.2), ``beta_q`` (1.0),
    ``alpha_pi`` (0.0) artificial viscosity (2.59)-(2.60); ``hourglass`` (0.05) Ganzenmueller
    coefficient; ``return_order`` (1 or 2) radial return (3.42)-(3.45) or (3.46)-(3.49);
    ``damage``, ``heating``, ``fracture`` (False) physics of (3.34), (3.23), (3.38);
    ``contact_stiffness`` (2.0), ``contact_every`` (5); ``cfl`` (0.3) factor on (2.62)-(2.63);
    ``specialised`` (True) step over the compact pair list with the plane-strain passes of
    :mod:`~meshless_plugin.impact.passes2d` (about twice as fast in 2D) and, in 3D, the
    half-list force pass of :mod:`~meshless_plugin.impact.passes3d`, instead of the generic
    3x3 gather passes of :mod:`~meshless_plugin.impact.terms` (same results to round-off).
    """

    _defaults: dict[str, Any] = {
        "kernel": "cubic", "h_factor": 1.3, "corrected": True, "alpha_q": 0.2, "beta_q": 1.0,
        "alpha_pi": 0.0, "hourglass": 0.05, "return_order": 1, "damage": False,
        "heating": False, "fracture": False, "contact_stiffness": 2.0, "contact_every": 5,
        "cfl": 0.3, "specialised": True,
    }

    def __init__(self, **kw: Any) -> None:
        self.options: dict[str, Any] = dict(self._defaults)
        self.configure(**kw)
        self.state: ParticleState | None = None
        self.pairs: ReferencePairs | None = None
        self.step_pairs: StepPairs | None = None
        self.contact: ContactSearch | None = None
        self.materials: list[Material] = []
        self.bodies: list[Body] = []
        self.contact_energy = 0.0

    def configure(self, **kw: Any) -> "TLSPHScheme":
        """Set options; unknown keys or bad values raise ``ValueError`` naming the key."""
        bad = sorted(set(kw) - set(self._defaults))
        if bad:
            raise ValueError(f"TLSPHScheme: unknown option(s) {', '.join(bad)}; "
                             f"known: {', '.join(sorted(self._defaults))}")
        if "return_order" in kw and kw["return_order"] not in (1, 2):
            raise ValueError(f"TLSPHScheme: return_order must be 1 or 2, got {kw['return_order']!r}")
        for key in ("h_factor", "cfl"):
            if key in kw and not float(kw[key]) > 0.0:
                raise ValueError(f"TLSPHScheme: {key} must be > 0, got {kw[key]!r}")
        self.options.update(kw)
        return self

    def __repr__(self) -> str:
        st = self.state
        opts = ", ".join(f"{k}={v!r}" for k, v in self.options.items()
                         if v != self._defaults[k])
        return f"TLSPHScheme({opts}; {st!r}, {self.pairs!r})"

    # ------------------------------------------------------------------ set-up
    def setup(self, bodies: Sequence[Body], dim: int,
              planes: Sequence[SymmetryPlane] = ()) -> ParticleState:
        """Create the state, the reference pairs (computed once) and the contact search."""
        o = self.options
        self.bodies = list(bodies)
        mats: list[Material] = []
        for b in bodies:
            if b.material not in mats:
                mats.append(b.material)
        self.materials = mats
        X = np.vstack([b.X for b in bodies])
        V = np.concatenate([b.V for b in bodies])
        body = np.concatenate([np.full(b.n, i, np.int32) for i, b in enumerate(bodies)])
        mat = np.concatenate([np.full(b.n, mats.index(b.material), np.int32) for b in bodies])
        spacing = np.concatenate([np.full(b.n, b.spacing) for b in bodies])
        h = o["h_factor"] * spacing
        rho0 = np.array([m.rho0 for m in mats])[mat]
        v0 = np.vstack([np.broadcast_to(b.velocity, (b.n, dim)) for b in bodies])
        T0 = np.array([m.T0 for m in mats])[mat]
        om0 = np.array([m.omega0 for m in mats])[mat]
        st = create_state(X, V, h, body, mat, rho0, v0, dim,
                          second_order=o["return_order"] == 2, damage=bool(o["damage"]),
                          heating=bool(o["heating"]), fracture=bool(o["fracture"]), T0=T0,
                          omega0=om0)
        st.c[:] = np.array([m.c_L for m in mats])[mat]
        self.mtab = material_table(mats)
        self.pairs = build_reference_pairs(st.X, V, h, body, dim, o["kernel"], planes,
                                           correct=bool(o["corrected"]))
        deg = np.diff(self.pairs.indptr)
        full = np.zeros(len(bodies))
        np.maximum.at(full, body, deg)
        surface = deg < 0.97 * full[body]
        K = np.array([m.K for m in mats])[mat]
        self.contact = ContactSearch(body, surface, spacing, K, dim, o["contact_stiffness"],
                                     every=o["contact_every"], mass=st.m)
        self.prm = np.array([o["alpha_q"], o["beta_q"], o["alpha_pi"], o["hourglass"],
                             o["return_order"], float(o["damage"]), float(o["heating"]),
                             float(o["fracture"])])
        self.state = st
        self.dt_loc = np.zeros(st.n)
        self.B = np.zeros((st.n, 3, 3))  # P C, formed by the stress pass for the force pass
        self.n_failed = 0
        self._E = self.mtab[st.mat, PARAM_INDEX["E"]]
        self.specialised = bool(o["specialised"])
        if self.specialised:
            self.step_pairs = build_step_pairs(self.pairs, st.V0, self._E, dim, o["hourglass"])
        self._buf = np.zeros((0, st.n, dim + 1))  # per-thread buffers of the half-list pass
        return st

    # ------------------------------------------------------------------ groups
    def groups(self) -> list[tuple[str, list[Callable[..., Any]]]]:
        """Ordered groups of terms; each group is one pass over the particles.

        Returns
        -------
        list of (name, [term, ...])
            ``kinematics`` (2.44)-(2.45); ``constitutive`` (3.28), (3.33), (3.34), (3.38),
            (3.42)-(3.49), (2.52), (2.58)-(2.62); ``forces`` (2.50), hourglass, contact (3.72).
        """
        return [
            ("kinematics", [terms.deformation_gradient]),
            ("constitutive", [terms.stress_update]),
            ("forces", [terms.pair_force, terms.hourglass_force, terms.contact_forces]),
        ]

    def compute_stress(self, dt: float) -> None:
        """Groups ``kinematics`` and ``constitutive`` (one fused parallel pass)."""
        st, pr = self.state, self.pairs
        if self.specialised and st.dim == 2:
            sp = self.step_pairs
            passes2d.kinematics_and_stress_2d(
                dt, self.prm, self.mtab, st.mat, sp.indptr, sp.nbr, sp.code, sp.dX, sp.vg,
                sp.mirrored, pr.C, st.u, st.v, st.F, st.S, st.p, st.e, st.rho, st.rho0,
                st.eps_p, st.lam_dot, st.omega, st.alpha, st.D, st.failed, st.T, st.d_rate,
                st.h, st.c, st.q_hg, st.sigma, st.P, self.B, self.dt_loc,
                numba.get_num_threads())
        else:
            terms.kinematics_and_stress(
                dt, st.dim, self.prm, self.mtab, st.mat, pr.indptr, pr.nbr, pr.code, pr.dX,
                pr.gfac, pr.active, pr.C, st.V0, st.u, st.v, st.F, st.S, st.p, st.e, st.rho,
                st.rho0, st.eps_p, st.lam_dot, st.omega, st.alpha, st.D, st.failed, st.T,
                st.d_rate, st.h, st.c, st.q_hg, st.sigma, st.P, self.B, self.dt_loc,
                numba.get_num_threads())
        if st.failed.size:
            nf = int(np.count_nonzero(st.failed))
            if nf > self.n_failed:
                self.break_bonds()
                self.n_failed = nf

    def break_bonds(self) -> None:
        """Macrofracture (3.38): cut the bonds of failed particles (a new free surface) and
        recompute the correction matrices (2.37) of the particles that lost bonds."""
        st, pr = self.state, self.pairs
        owner = np.repeat(np.arange(st.n), np.diff(pr.indptr))
        failed = st.failed != 0
        pr.active[failed[owner] | failed[pr.nbr]] = 0
        self.refresh_pairs()

    def refresh_pairs(self) -> None:
        """After ``pairs.active`` changed: recompute the correction matrices (2.37) and the
        compact pair list of the step loop."""
        st = self.state
        update_corrections(self.pairs, st.V0, st.dim)
        if self.specialised:
            self.step_pairs = build_step_pairs(self.pairs, st.V0, self._E, st.dim,
                                               self.options["hourglass"])

    def compute_forces(self, step: int) -> None:
        """Group ``forces``: stress and hourglass pair forces, then contact."""
        st, pr = self.state, self.pairs
        if self.specialised:
            sp = self.step_pairs
            nt = numba.get_num_threads()
            if self._buf.shape[0] != nt:
                self._buf = np.zeros((nt, st.n, st.dim + 1))
            forces = (passes2d.internal_forces_2d_half if st.dim == 2
                      else passes3d.internal_forces_3d_half)
            forces(
                bool(self.prm[3] > 0.0), sp.half_indptr, sp.half_nbr, sp.half_code, sp.half_dX,
                sp.half_vvg, sp.half_hgc, sp.mirrored, st.m, st.u, st.v, st.F, self.B,
                self._buf, st.a, st.q_hg)
        else:
            terms.internal_forces(st.dim, self.prm, self.mtab, st.mat, pr.indptr, pr.nbr,
                                  pr.code, pr.dX, pr.w, pr.gfac, pr.active, st.V0, st.m, st.u,
                                  st.v, st.F, self.B, st.a, st.q_hg, numba.get_num_threads())
        self.contact_energy = 0.0
        c = self.contact
        if c.enabled:
            c.update(st.X, st.u, step)
            if c.ca.size:
                self.contact_energy = terms.contact_forces(st.dim, c.ca, c.cb, c.d0, c.kc,
                                                           st.u, st.X, st.m, st.a)

    def stable_dt(self, bounds: tuple[float, float] | None = None) -> float:
        """Time step (2.62)-(2.63): ``cfl * min_a min(h / (c + 0.6 (alpha c + beta h |div v|)),
        sqrt(h / |a|))``.

        ``bounds = (min dt_loc, min sqrt(h / |a|))`` when the caller has them already (the
        integrator's fused half-kick computes them)."""
        st = self.state
        if bounds is None:
            amag = np.sqrt(np.einsum("ij,ij->i", st.a, st.a))
            big = amag > 0.0
            ta = np.sqrt(st.h[big] / amag[big]).min() if big.any() else np.inf
            dt_c = self.dt_loc.min() if st.step > 0 else float(np.min(st.h / st.c))
        else:
            dt_c, ta = bounds
        dt = self.options["cfl"] * float(min(dt_c, ta))
        c = self.contact
        if c is not None and c.enabled and c.omega_max > 0.0:
            dt = min(dt, 0.3 / c.omega_max)  # resolve the penalty springs of contact (3.72)
        return dt
