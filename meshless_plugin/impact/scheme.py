"""The total-Lagrangian SPH scheme for solids: configuration, set-up and the two passes of a step.

As in PySPH, :class:`TLSPHScheme` only says *what* is computed and in which order: the groups
``kinematics`` and ``constitutive`` (:meth:`TLSPHScheme.compute_stress`, one pass) and
``forces`` (:meth:`TLSPHScheme.compute_forces`). The physics of the groups is in
:mod:`~meshless_plugin.impact.terms`, the loops in :mod:`~meshless_plugin.impact.passes2d` and
:mod:`~meshless_plugin.impact.passes3d`, and the time integration in
:mod:`~meshless_plugin.impact.integrator`.
"""

from __future__ import annotations

from typing import Any, Sequence

import numba
import numpy as np

from .bodies import Body
from .contact import ContactSearch
from .materials import PARAM_INDEX, Material, material_table
from .pairs import (
    ReferencePairs,
    StepPairs,
    SymmetryPlane,
    build_reference_pairs,
    build_step_pairs,
    update_corrections,
)
from .passes2d import internal_forces_2d_half, kinematics_and_stress_2d
from .passes3d import internal_forces_3d_half, kinematics_and_stress_3d
from .state import ParticleState, create_state
from .terms import PRM, contact_forces

__all__ = ["TLSPHScheme"]


class TLSPHScheme:
    r"""Total-Lagrangian SPH for elastic-plastic, damageable solids.

    Options (:meth:`configure`; unknown keys raise ``ValueError``):

    ``kernel`` ("cubic") kernel, Eq. (2.56); ``h_factor`` (1.3) ``h = h_factor * spacing``;
    ``corrected`` (True) corrected gradients (2.36); ``alpha_q`` (0.2), ``beta_q`` (1.0),
    ``alpha_pi`` (0.0) artificial viscosity (2.59)-(2.60); ``hourglass`` (0.05) Ganzenmueller
    coefficient; ``return_order`` (1 or 2) radial return (3.42)-(3.45) or (3.46)-(3.49);
    ``damage``, ``heating``, ``fracture`` (False) physics of (3.34), (3.23), (3.38);
    ``av_heating`` (False) with ``heating``, the artificial-viscosity work (2.58)-(2.61) per
    unit mass also heats, ``dT/dt += pw_av / (rho c_v)`` (not in ``D`` of (3.38));
    ``contact_stiffness`` (2.0), ``contact_every`` (5); ``cfl`` (0.3) factor on (2.62)-(2.63);
    ``specialised`` (True) in 2D, the plane-strain passes of
    :mod:`~meshless_plugin.impact.passes2d` (about twice as fast) instead of the generic 3x3
    passes of :mod:`~meshless_plugin.impact.passes3d` (the same terms of
    :mod:`~meshless_plugin.impact.terms`, same results to round-off; 3D always uses these);
    ``axisymmetric`` (False) 2D axisymmetry about the axis ``r = 0``, with ``x_0 = z`` (axial)
    and ``x_1 = r >= 0`` (radial); requires ``dim = 2`` and the specialised passes.

    Notes
    -----
    **Axisymmetry** is total-Lagrangian SPH with the reference volume per radian
    ``V_I = R_I A_I`` (``2 pi R dA`` over the whole ring; ``R`` the reference radius, ``A`` the
    cell area in the ``(z, r)`` plane), the cylindrical SPH of Petschek and Libersky (1993)
    with the hoop terms taken from the energy, as in Brookshaw (2003) and Garcia-Senz et al.
    (2009). Mass ``m = rho0 R A``; the corrected gradients (2.36)-(2.38) are formed with the
    weights ``V_J``, so ``F`` (2.45) is exact for linear fields also here. The deformation
    gradient gains the hoop stretch ``F_thth = r / R = 1 + u_r / R`` (rate ``v_r / R``), which
    enters ``det F``, the density (2.44), the stress update and the energy (2.52). The force is
    minus the velocity derivative of the internal power ``sum_I V_I (P_I : dF_I/dt)``: the
    plane force (2.50) with the ring volumes plus the explicit hoop term,

    .. math:: \mathbf f_I = \sum_J V_I V_J (\mathbf P_I \mathbf C_I
              + \mathbf S \mathbf P_J \mathbf C_J \mathbf S)\, \mathbf g_{IJ}
              - V_I \frac{P_{\theta\Theta, I}}{R_I}\, \mathbf e_r .

    The in-plane sum reproduces the hoop terms ``(P_rR - P_thTh) / R`` and ``P_zR / R`` of the
    cylindrical divergence, so a homogeneous stress gives no force (exactly, a test checks it).

    **Axis.** ``r = 0`` is a mirror plane (added if the scene does not name it): particles near
    it see their images with ``v_r -> -v_r``, so the radial velocity is odd in ``r`` and
    vanishes on the axis. The ring weight ``r`` is odd too, so an image carries the signed
    volume ``-R_J A_J`` in the gradient sums and in the particle's own term of the force
    (stored by flipping the sign of the kernel-gradient factor of the image pairs); in the
    partner term ``S P_J C_J S`` of an image pair the weight is ``r C(r) = +1``, so that term
    keeps the positive volume (:meth:`_axis_partner_terms`, a correction over the few image
    pairs). With the partner term of the exact derivative instead, a homogeneous stress
    leaves residual forces of 45 % and 16 % of the hoop term on the two rows next to the axis
    (with unsigned images, weight ``|r|``, they are larger: up to the hoop term itself). In
    the copper plate impact those residuals drove the axis particles inwards at 50 m/s and
    raised the axial stress there by 80 %. The price of the correction is that it is not the
    exact derivative of the power, so energy and axial momentum are conserved only up to a
    term from the axis rows. Over an elastic impact of discs the drift is 0.55 % at 10
    spacings of radius (0.29 % without the correction), and 0.30 % at 20 spacings, the same as
    without it. Axial momentum is conserved to 2e-4 (1e-5 at 40 spacings); the tests measure
    both. Particles may not sit on the axis (``R > 0``; box lattices are cell-centred,
    ``R >= dx / 2``). Hourglass control keeps the positive ring volumes in its pair
    coefficients, and contact is a ring of springs ``k (R_i + R_j) / 2``, so both conserve
    energy as in plane strain. Energies are per radian (``2 pi`` times for the whole body).

    References
    ----------
    * A. G. Petschek, L. D. Libersky, "Cylindrical smoothed particle hydrodynamics",
      J. Comput. Phys. 109 (1993) 76-83.
    * L. Brookshaw, "An equation of state for an ideal gas: axisymmetric SPH", ANZIAM J. 44E
      (2003) C114-C139.
    * D. Garcia-Senz, A. Relano, R. M. Cabezon, E. Bravo, "Axisymmetric smoothed particle
      hydrodynamics with self-gravity", MNRAS 392 (2009) 346-360.
    """

    _defaults: dict[str, Any] = {
        "kernel": "cubic", "h_factor": 1.3, "corrected": True, "alpha_q": 0.2, "beta_q": 1.0,
        "alpha_pi": 0.0, "hourglass": 0.05, "return_order": 1, "damage": False,
        "heating": False, "av_heating": False, "fracture": False, "contact_stiffness": 2.0,
        "contact_every": 5, "cfl": 0.3, "specialised": True, "axisymmetric": False,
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
        if "axisymmetric" in kw and not isinstance(kw["axisymmetric"], bool):
            raise ValueError(f"TLSPHScheme: axisymmetric must be true or false, "
                             f"got {kw['axisymmetric']!r}")
        if "av_heating" in kw and not isinstance(kw["av_heating"], bool):
            raise ValueError(f"TLSPHScheme: av_heating must be true or false, "
                             f"got {kw['av_heating']!r}")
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
        axisym = bool(o["axisymmetric"])
        planes = list(planes)
        if axisym:
            if dim != 2 or not o["specialised"]:
                raise ValueError("TLSPHScheme: axisymmetric needs dim = 2 and specialised = true")
            rmin = min(float(b.X[:, 1].min()) for b in bodies)
            if not rmin > 0.0:
                raise ValueError(f"TLSPHScheme: axisymmetric needs every particle at r = x_1 > 0 "
                                 f"(the axis is x_1 = 0), got r = {rmin!r}")
            if any(int(a) == 1 and float(c) != 0.0 for a, c in planes):
                raise ValueError("TLSPHScheme: in axisymmetry the only symmetry plane normal to "
                                 "r (axis 1) is the axis r = 0")
            if not any(int(a) == 1 for a, c in planes):
                planes.append((1, 0.0))  # the axis: mirror images across r = 0
        self.bodies = list(bodies)
        mats: list[Material] = []
        for b in bodies:
            if b.material not in mats:
                mats.append(b.material)
        self.materials = mats
        X = np.vstack([b.X for b in bodies])
        V = np.concatenate([b.V for b in bodies])
        if axisym:
            V = V * X[:, 1]  # ring volume per radian R A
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
        #: reference radius R per particle in axisymmetry (empty in plane strain and 3D)
        self.r_axis = st.X[:, 1].copy() if axisym else np.zeros(0)
        self.mtab = material_table(mats)
        self.pairs = build_reference_pairs(st.X, V, h, body, dim, o["kernel"], planes,
                                           correct=bool(o["corrected"]))
        if axisym:  # images across the axis carry the signed ring volume -R_J A_J
            self.pairs.gfac[(self.pairs.code & 2) != 0] *= -1.0
            if o["corrected"]:
                update_corrections(self.pairs, V, dim, relative=True)
        deg = np.diff(self.pairs.indptr)
        full = np.zeros(len(bodies))
        np.maximum.at(full, body, deg)
        surface = deg < 0.97 * full[body]
        K = np.array([m.K for m in mats])[mat]
        self.contact = ContactSearch(body, surface, spacing, K, dim, o["contact_stiffness"],
                                     every=o["contact_every"], mass=st.m,
                                     weight=self.r_axis if axisym else None)
        prm = {"alpha_q": o["alpha_q"], "beta_q": o["beta_q"], "alpha_pi": o["alpha_pi"],
               "hourglass": o["hourglass"], "order": o["return_order"],
               "damage": float(o["damage"]), "heating": float(o["heating"]),
               "fracture": float(o["fracture"]),
               "av_heating": float(bool(o["heating"]) and bool(o["av_heating"]))}
        self.prm = np.zeros(len(PRM))  # the parameter vector of the passes, layout PRM
        for key, i in PRM.items():
            self.prm[i] = prm[key]
        self.state = st
        self.dt_loc = np.zeros(st.n)
        self.B = np.zeros((st.n, 3, 3))  # P C, formed by the stress pass for the force pass
        self.n_failed = 0
        self._E = self.mtab[st.mat, PARAM_INDEX["E"]]
        self.specialised = bool(o["specialised"])
        #: the dimension the passes are compiled for (3: the generic 3x3 passes)
        self.pass_dim = 2 if self.specialised and dim == 2 else 3
        self.step_pairs = build_step_pairs(self.pairs, st.V0, self._E, self.pass_dim,
                                           o["hourglass"])
        self._buf = np.zeros((0, st.n, self.pass_dim + 1))  # per-thread half-list buffers
        if axisym:
            self._axis_images()
        return st

    def compute_stress(self, dt: float) -> None:
        """Groups ``kinematics`` and ``constitutive`` (one fused parallel pass)."""
        st, pr, sp = self.state, self.pairs, self.step_pairs
        args = (dt, self.prm, self.mtab, st.mat, sp.indptr, sp.nbr, sp.code, sp.dX, sp.vg,
                sp.mirrored, pr.C, st.u, st.v, st.F, st.S, st.p, st.e, st.rho, st.rho0,
                st.eps_p, st.lam_dot, st.omega, st.alpha, st.D, st.failed, st.T, st.d_rate,
                st.h, st.c, st.q_hg, st.sigma, st.P, self.B, self.dt_loc,
                numba.get_num_threads())
        if self.pass_dim == 2:
            kinematics_and_stress_2d(*args, self.r_axis)
        else:
            kinematics_and_stress_3d(*args)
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
        update_corrections(self.pairs, st.V0, st.dim, relative=self.r_axis.size > 0)
        self.step_pairs = build_step_pairs(self.pairs, st.V0, self._E, self.pass_dim,
                                           self.options["hourglass"])
        if self.r_axis.size:
            self._axis_images()

    def compute_forces(self, step: int) -> None:
        """Group ``forces``: stress and hourglass pair forces, then contact."""
        st, sp = self.state, self.step_pairs
        nt = numba.get_num_threads()
        if self._buf.shape[0] != nt:
            self._buf = np.zeros((nt, st.n, self.pass_dim + 1))
        forces = internal_forces_2d_half if self.pass_dim == 2 else internal_forces_3d_half
        forces(bool(self.prm[PRM["hourglass"]] > 0.0), sp.half_indptr, sp.half_nbr, sp.half_code, sp.half_dX,
               sp.half_vvg, sp.half_hgc, sp.mirrored, st.m, st.u, st.v, st.F, self.B, self._buf,
               st.a, st.q_hg)
        if self.r_axis.size:  # hoop term -V P_thTh / R e_r of the power V P : dF/dt
            st.a[:, 1] -= st.P[:, 2, 2] / (st.rho0 * self.r_axis)
            self._axis_partner_terms()
        self.contact_energy = 0.0
        c = self.contact
        if c.enabled:
            c.update(st.X, st.u, step)
            if c.ca.size:
                self.contact_energy = contact_forces(st.dim, c.ca, c.cb, c.d0, c.kc,
                                                           st.u, st.X, st.m, st.a)

    def _axis_images(self) -> None:
        """The pairs of the step list whose partner is an image across the axis (few)."""
        sp, st = self.step_pairs, self.state
        owner = np.repeat(np.arange(st.n), np.diff(sp.indptr))
        k = np.flatnonzero((sp.code & 2) != 0)
        self._ax_I = owner[k]
        self._ax_J = sp.nbr[k]
        sg = 1.0 - 2.0 * ((sp.code[k, None] >> np.arange(2, dtype=np.uint8)) & 1)
        self._ax_s = sg
        self._ax_w = (-2.0 * st.V0[owner[k]] * sp.vg[k])[:, None] * sp.dX[k]  # -2 V_I V_J g

    def _axis_partner_terms(self) -> None:
        """Partner terms of the image pairs with the weight ``+R_J`` (see the class notes)."""
        I, J, s, w = self._ax_I, self._ax_J, self._ax_s, self._ax_w
        if I.size == 0:
            return
        st = self.state
        BJ = self.B[J, :2, :2] * (s[:, :, None] * s[:, None, :])  # S B_J S
        df = np.einsum("kab,kb->ka", BJ, w)
        acc = np.zeros((st.n, 2))
        np.add.at(acc, I, df)
        st.a[:, :2] += acc / st.m[:, None]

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
