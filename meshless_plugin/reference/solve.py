"""A small PETSc KSP driver for the assembled reference systems (options under a prefix, then removed)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import numpy.typing as npt
from petsc4py import PETSc

from .._parallel import raise_collectively

__all__ = ["solve_system", "DEFAULT_OPTIONS"]

DEFAULT_OPTIONS: dict[str, Any] = {"ksp_type": "cg", "pc_type": "hypre", "ksp_rtol": 1e-12, "ksp_atol": 1e-14}
"""Default solver: CG with BoomerAMG (the TPFA/FEM P1 matrices are SPD)."""


def solve_system(
    A: PETSc.Mat,
    b: PETSc.Vec,
    petsc_options: dict[str, Any] | None = None,
    petsc_options_prefix: str = "reference_",
) -> tuple[npt.NDArray[np.float64], dict[str, Any]]:
    """Solve ``A u = b`` with a KSP configured from ``petsc_options`` under ``petsc_options_prefix``.

    Parameters
    ----------
    A, b : PETSc.Mat, PETSc.Vec
        The system (not destroyed here).
    petsc_options : dict, optional
        Defaults to :data:`DEFAULT_OPTIONS`; use e.g. ``{"ksp_type": "gmres", "pc_type": "lu",
        "pc_factor_mat_solver_type": "mumps"}`` for the non-symmetric MPFA matrices.
    petsc_options_prefix : str
        Options prefix of the KSP; options are pushed before ``setFromOptions`` and deleted after.

    Returns
    -------
    u : array
        Owned values of the solution.
    info : dict
        ``iterations``, ``converged_reason``, ``residual_norm``, ``setup_time``, ``solve_time``.

    Raises
    ------
    RuntimeError
        On every rank if the KSP diverged (the reason is named).
    """
    opts = PETSc.Options()
    options = dict(DEFAULT_OPTIONS if petsc_options is None else petsc_options)
    for k, v in options.items():
        opts[f"{petsc_options_prefix}{k}"] = v
    ksp = PETSc.KSP().create(A.getComm())
    x = A.createVecRight()
    try:
        ksp.setOptionsPrefix(petsc_options_prefix)
        ksp.setOperators(A)
        ksp.setFromOptions()
        t0 = time.perf_counter()
        ksp.setUp()
        t1 = time.perf_counter()
        ksp.solve(b, x)
        t2 = time.perf_counter()
        reason = ksp.getConvergedReason()
        info = {
            "iterations": ksp.getIterationNumber(),
            "converged_reason": int(reason),
            "residual_norm": ksp.getResidualNorm(),
            "setup_time": t1 - t0,
            "solve_time": t2 - t1,
        }
        u = x.array.copy()
    finally:
        for k in options:
            opts.delValue(f"{petsc_options_prefix}{k}")
        ksp.destroy()
        x.destroy()
    raise_collectively(
        A.getComm().tompi4py(),
        f"KSP '{petsc_options_prefix}' diverged with reason {reason}" if reason < 0 else None,
        RuntimeError,
    )
    return u, info
