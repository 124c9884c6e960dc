"""The one error module: every L2 and max error of every method comes from here.

A method's error is measured **at its own unknowns, with their control volumes** as quadrature
weights ``w``: the particle volume ``V_J`` (meshless schemes), the cell volume (TPFA, MPFA-O, RT0),
the lumped FEM mass ``int phi_i dx`` (FEM, :func:`lumped_mass`). Unknowns can be left out with a
``mask`` (the Dirichlet unknowns, whose error is zero by construction for the nodal methods and which
cell-centred methods do not have). All functions are collective over ``comm`` and take owned values.

The measures, each with its own name (no norm is ever switched silently):

* :func:`relative_l2` -- ``||u_h - u||_w / ||u||_w``, the discrete L2 norm relative to the exact
  (or reference) solution's norm: the primary error, record key ``l2_rel``;
* :func:`pointwise_relative_l2` -- the thesis' Eq. (4.81), the volume-weighted RMS of the pointwise
  relative error ``(u - u_h) / u``; ``None`` where ``min |u|`` over the points is not well away from
  zero (``<= zero_tol * max |u|``), record key ``l2_rel_4_81``;
* :func:`rms` -- ``[sum w e^2 / sum w]^(1/2)``, the volume-weighted RMS of Eq. (4.77) (absolute),
  record key ``l2``; :func:`l2_error` is the same on a point cloud;
* :func:`max_abs` -- ``max |e|``, record key ``max_abs``; :func:`max_relative` -- ``max |e / u|``,
  the "maximum relative error" of Fig. 4.13 (``None`` where ``|u|`` comes near zero), key ``max_rel``;
* :func:`continuous_l2_error` -- FEM's natural norm ``||u_h - u||_{L2(Omega)}`` (dolfinx), and
  :func:`continuous_relative_l2` relative to ``||u||_{L2(Omega)}``, record key ``l2_rel_fem`` (FEM runs).

:func:`error_record` gives the record's ``error`` table from these, :func:`difference_record` the
table of a solution against a reference solution (SPE10 against TPFA).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from mpi4py import MPI

__all__ = ["ZERO_TOL", "weighted_norm", "rms", "relative_l2", "pointwise_relative_l2", "max_abs",
           "max_relative", "error_record", "difference_record", "l2_error", "lumped_mass", "continuous_l2_error",
           "continuous_relative_l2"]

#: (4.81) is reported only where ``min |u| > ZERO_TOL * max |u|`` over the error points: "well away from
#: zero" (every shipped scene with an exact solution that the thesis measures with (4.81) has
#: ``min |u| / max |u| >= 0.2`` at its particles; the L-shape, whose ``u`` vanishes on two sides, has not)
ZERO_TOL = 1e-2


def _masked(mask: npt.ArrayLike | None, *arrays: npt.ArrayLike) -> list[np.ndarray]:
    arrs = [np.asarray(a, dtype=float) for a in arrays]
    n = len(arrs[0])
    for a in arrs[1:]:
        if len(a) != n:
            raise ValueError(f"error arrays differ in length ({n} and {len(a)} owned values)")
    if mask is None:
        return arrs
    m = np.asarray(mask, bool)
    if m.shape != (n,):
        raise ValueError(f"mask has shape {m.shape}, expected ({n},)")
    return [a[m] for a in arrs]


def _sum(comm: Any, v: np.ndarray) -> float:
    return float(comm.allreduce(float(np.sum(v))))


def weighted_norm(comm: Any, v: npt.ArrayLike, weights: npt.ArrayLike,
                  mask: npt.ArrayLike | None = None) -> float:
    """``[sum_J w_J v_J^2]^(1/2)`` over the owned (masked) values of every rank.

    Examples
    --------
    >>> weighted_norm(MPI.COMM_SELF, [3.0, 4.0], [1.0, 1.0])
    5.0
    """
    v, w = _masked(mask, v, weights)
    return float(np.sqrt(_sum(comm, w * v * v)))


def rms(comm: Any, v: npt.ArrayLike, weights: npt.ArrayLike, mask: npt.ArrayLike | None = None) -> float:
    """Volume-weighted RMS ``[sum w v^2 / sum w]^(1/2)``, the norm of Eq. (4.77) (0 if no points).

    Examples
    --------
    >>> rms(MPI.COMM_SELF, [1.0, 3.0], [3.0, 1.0])
    1.7320508075688772
    """
    v, w = _masked(mask, v, weights)
    den = _sum(comm, w)
    return float(np.sqrt(_sum(comm, w * v * v) / den)) if den > 0 else 0.0


def relative_l2(comm: Any, uh: npt.ArrayLike, u: npt.ArrayLike, weights: npt.ArrayLike,
                mask: npt.ArrayLike | None = None) -> float:
    """``||u_h - u||_w / ||u||_w``: the primary error (record key ``l2_rel``).

    Raises ``ValueError`` when ``||u||_w = 0`` (a relative error of a zero solution is undefined).

    Examples
    --------
    >>> relative_l2(MPI.COMM_SELF, [1.1, 2.0], [1.0, 2.0], [1.0, 1.0])  # doctest: +ELLIPSIS
    0.0447...
    """
    uh, u, w = _masked(mask, uh, u, weights)
    den = _sum(comm, w * u * u)
    if not den > 0:
        raise ValueError("relative L2 error: the exact (reference) solution is zero at every error point")
    return float(np.sqrt(_sum(comm, w * (uh - u) ** 2) / den))


def pointwise_relative_l2(comm: Any, uh: npt.ArrayLike, u: npt.ArrayLike, weights: npt.ArrayLike,
                          mask: npt.ArrayLike | None = None, zero_tol: float = ZERO_TOL) -> float | None:
    """Eq. (4.81): ``[sum w ((u - u_h)/u)^2 / sum w]^(1/2)``, or ``None`` where it is undefined.

    Undefined (``None``) when some error point has ``|u| <= zero_tol * max |u|``: to leave such
    points out, pass a ``mask`` that excludes them -- the choice is the caller's, never made here.

    Examples
    --------
    >>> pointwise_relative_l2(MPI.COMM_SELF, [1.1, 2.2], [1.0, 2.0], [1.0, 1.0])  # doctest: +ELLIPSIS
    0.1000...
    >>> pointwise_relative_l2(MPI.COMM_SELF, [0.1, 2.2], [0.0, 2.0], [1.0, 1.0]) is None
    True
    """
    uh, u, w = _masked(mask, uh, u, weights)
    if not _defined(comm, u, zero_tol):
        return None
    den = _sum(comm, w)
    return float(np.sqrt(_sum(comm, w * ((u - uh) / u) ** 2) / den))


def max_abs(comm: Any, e: npt.ArrayLike, mask: npt.ArrayLike | None = None) -> float:
    """``max |e|`` over the owned (masked) values of every rank (0 if there are none)."""
    (e,) = _masked(mask, e)
    return float(comm.allreduce(float(np.max(np.abs(e))) if len(e) else 0.0, op=MPI.MAX))


def _defined(comm: Any, u: np.ndarray, zero_tol: float) -> bool:
    umax = comm.allreduce(float(np.max(np.abs(u))) if len(u) else 0.0, op=MPI.MAX)
    umin = comm.allreduce(float(np.min(np.abs(u))) if len(u) else np.inf, op=MPI.MIN)
    return bool(umax > 0 and umin > zero_tol * umax)


def max_relative(comm: Any, uh: npt.ArrayLike, u: npt.ArrayLike, mask: npt.ArrayLike | None = None,
                 zero_tol: float = ZERO_TOL) -> float | None:
    """``max |u_h - u| / |u|`` (Fig. 4.13's "maximum relative error"), ``None`` where some point has
    ``|u| <= zero_tol * max |u|``.

    Examples
    --------
    >>> max_relative(MPI.COMM_SELF, [1.1, 2.0], [1.0, 2.0])  # doctest: +ELLIPSIS
    0.1000...
    """
    uh, u = _masked(mask, uh, u)
    if not _defined(comm, u, zero_tol):
        return None
    return max_abs(comm, (uh - u) / u)


def error_record(comm: Any, uh: npt.ArrayLike, u: npt.ArrayLike, weights: npt.ArrayLike,
                 mask: npt.ArrayLike | None = None, zero_tol: float = ZERO_TOL,
                 measured_at: str = "all") -> dict[str, Any]:
    """The ``error`` table of a run record: ``l2_rel`` (:func:`relative_l2`), ``l2_rel_4_81``
    (:func:`pointwise_relative_l2`, ``None`` where undefined), ``l2`` (:func:`rms`), ``max_abs``,
    and ``measured_at`` (which unknowns were measured, e.g. ``"non-Dirichlet"``)."""
    uh = np.asarray(uh, float)
    u = np.asarray(u, float)
    e = uh - u
    return {"l2_rel": relative_l2(comm, uh, u, weights, mask),
            "l2_rel_4_81": pointwise_relative_l2(comm, uh, u, weights, mask, zero_tol),
            "l2": rms(comm, e, weights, mask), "max_abs": max_abs(comm, e, mask), "measured_at": measured_at}


def difference_record(comm: Any, uh: npt.ArrayLike, ref: npt.ArrayLike, weights: npt.ArrayLike,
                      mask: npt.ArrayLike | None = None, zero_tol: float = ZERO_TOL) -> dict[str, Any]:
    """A solution against a reference solution at the same unknowns: the keys of :func:`error_record`
    plus ``max_rel`` (:func:`max_relative`) and ``max_diff_rel`` (``max |u_h - ref| / max |ref|``)."""
    rec = error_record(comm, uh, ref, weights, mask, zero_tol, measured_at="reference cells")
    rec["max_rel"] = max_relative(comm, uh, ref, mask, zero_tol)
    ref_max = max_abs(comm, ref, mask)
    rec["max_diff_rel"] = rec["max_abs"] / ref_max if ref_max > 0 else None
    return rec


def l2_error(cloud: Any, e: npt.ArrayLike, mask: npt.ArrayLike | None = None) -> float:
    """:func:`rms` of owned particle values ``e`` with the particle volumes, Eq. (4.77)."""
    n = cloud.n_owned
    m = None if mask is None else np.asarray(mask, bool)[:n]
    return rms(cloud.comm, np.asarray(e)[:n], cloud.volume[:n], m)


def lumped_mass(V: Any) -> npt.NDArray[np.float64]:
    """``int phi_i dx`` of every owned dof of a scalar dolfinx space: the FEM control volumes.

    The row sums of the mass matrix, a quadrature exact on the space: positive for P1, Q1 and Q2; zero
    at the vertices of P2 triangles (whose vertex basis functions integrate to zero), so there the
    edge-midpoint dofs carry the weight."""
    import dolfinx.fem as fem
    import dolfinx.fem.petsc  # noqa: F401
    import ufl
    from petsc4py import PETSc

    b = fem.petsc.assemble_vector(fem.form(ufl.TestFunction(V) * ufl.dx))
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    out = np.array(b.getArray(readonly=True), copy=True)[: V.dofmap.index_map.size_local]
    b.destroy()
    return out


def continuous_relative_l2(uh: Any, exact: Any, degree_raise: int = 3) -> float:
    """``||u_h - u||_{L2(Omega)} / ||u||_{L2(Omega)}`` of a dolfinx Function (record key ``l2_rel_fem``)."""
    import dolfinx.fem as fem

    zero = fem.Function(uh.function_space)
    den = continuous_l2_error(zero, exact, degree_raise)
    if not den > 0:
        raise ValueError("relative L2 error: the exact solution is zero on the whole domain")
    return continuous_l2_error(uh, exact, degree_raise) / den


def continuous_l2_error(uh: Any, exact: Any, degree_raise: int = 3) -> float:
    """FEM's natural norm ``||u_h - u||_{L2(Omega)}`` of a dolfinx Function (collective).

    ``exact`` is a UFL expression or a NumPy callable of points ``(m, gdim)``, interpolated into a
    Lagrange space of degree ``deg(u_h) + degree_raise``.
    """
    import dolfinx.fem as fem
    import ufl

    mesh = uh.function_space.mesh
    if not isinstance(exact, ufl.core.expr.Expr):
        deg = uh.function_space.ufl_element().embedded_superdegree + degree_raise
        Q = fem.functionspace(mesh, ("Lagrange", deg))
        eh = fem.Function(Q)
        gdim = mesh.geometry.dim
        fun = exact
        eh.interpolate(lambda x: np.broadcast_to(np.asarray(fun(x[:gdim].T), float), (x.shape[1],)).copy())
        exact = eh
    err = fem.form(ufl.inner(uh - exact, uh - exact) * ufl.dx)
    return float(np.sqrt(mesh.comm.allreduce(fem.assemble_scalar(err), op=MPI.SUM)))
