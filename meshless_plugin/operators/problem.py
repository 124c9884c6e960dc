"""A linear Darcy problem on a point cloud, the meshless analogue of ``dolfinx.fem.petsc.LinearProblem``.

:class:`LinearProblem` takes a cloud (or a dolfinx mesh or function space, whose vertices or dofs
become the particles), a mobility (scalar, per-particle values, a tensor or a callable of the
points), Dirichlet and Neumann boundary conditions, a source and PETSc options; it assembles the
operator and right-hand side and solves:

>>> from mpi4py import MPI
>>> from meshless_plugin.cloud import create_box_cloud
>>> cloud = create_box_cloud([[0, 1], [0, 1]], [9, 9], comm=MPI.COMM_SELF)
>>> problem = LinearProblem(cloud, 1.0, dirichlet="all", dirichlet_values=lambda x: 1 + x[:, 0],
...                         petsc_options={"ksp_type": "preonly", "pc_type": "lu"})
>>> u = problem.solve()
>>> bool(abs(u - (1 + cloud.x[:cloud.n_owned, 0])).max() < 1e-10)
True
>>> problem.destroy()

The rows (the rules live here, the scene runner uses them):

* scheme rows: ``A u = q`` with the source ``q`` at the particle, ``A ~ -div(m grad u)``;
* Dirichlet rows: ``D u_I = D g_I``, with ``D`` the operator's Dirichlet diagonal (``"auto"``: the
  mean diagonal of the scheme rows, so that Krylov methods see rows of one size);
* Neumann rows, Eq. (4.85) divided by ``h_I``: right-hand side ``g_N / h_I`` with ``g_N = n.K grad u``
  the outward flux; where a particle is on a Dirichlet and a Neumann side, Dirichlet wins.

PETSc options are pushed into the options database under the problem's prefix for the set-up and the
solve and removed afterwards, as dolfinx does (:func:`~meshless_plugin._parallel.pushed_options`);
an option PETSc did not use raises ``ValueError`` naming it.
"""

from __future__ import annotations

import itertools
import time
from typing import Any

import numpy as np
import numpy.typing as npt
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import pushed_options, raise_collectively, unused_options
from ..cloud import PointCloud
from .assembly import create_vector
from .isotropic import ISOTROPIC_SCHEMES, assemble_isotropic
from .mmpfa import TENSOR_SCHEMES, assemble_mmpfa

__all__ = ["LinearProblem", "SolverInfo", "solve_linear_system", "DEFAULT_PETSC_OPTIONS"]

#: solver used when none is given: GMRES + BoomerAMG to a tight tolerance
DEFAULT_PETSC_OPTIONS = {"ksp_type": "gmres", "ksp_gmres_restart": 200, "pc_type": "hypre",
                         "pc_hypre_type": "boomeramg", "ksp_rtol": 1e-10, "ksp_atol": 1e-50, "ksp_max_it": 2000}

_counter = itertools.count()


class SolverInfo(dict):
    """What the KSP did: ``iterations``, ``converged``, ``reason`` (name), ``ksp_type``, ``pc_type``,
    ``residual_norm``, and the seconds ``setup`` and ``solve``."""


def _reason_name(reason: int) -> str:
    return next((k for k, v in vars(PETSc.KSP.ConvergedReason).items()
                 if isinstance(v, int) and v == reason and not k.startswith("_")), str(reason))


def solve_linear_system(A: PETSc.Mat, b: PETSc.Vec, petsc_options: dict[str, Any] | None = None,
                        prefix: str = "meshless_") -> tuple[PETSc.Vec, SolverInfo]:
    """Solve ``A x = b`` with a KSP configured from ``petsc_options`` under ``prefix``.

    Returns the solution vector (the caller destroys it) and a :class:`SolverInfo`. Options are
    removed from the database afterwards; options PETSc did not use raise ``ValueError``.
    """
    comm = A.getComm().tompi4py()
    options = dict(DEFAULT_PETSC_OPTIONS if petsc_options is None else petsc_options)
    x = A.createVecRight()
    ksp = PETSc.KSP().create(comm)
    try:
        with pushed_options(prefix, options):
            ksp.setOptionsPrefix(prefix)
            ksp.setOperators(A)
            ksp.setFromOptions()
            t0 = time.perf_counter()
            ksp.setUp()
            t1 = time.perf_counter()
            ksp.solve(b, x)
            t2 = time.perf_counter()
            unused = unused_options(prefix, options)  # after the solve: -ksp_view etc. count too
        if unused:
            x.destroy()
            raise ValueError(f"[solver] unknown or unused PETSc option(s): {', '.join(unused)} "
                             f"(ksp_type = {options.get('ksp_type', 'default')}, "
                             f"pc_type = {options.get('pc_type', 'default')})")
        reason = int(ksp.getConvergedReason())
        info = SolverInfo(iterations=int(ksp.getIterationNumber()), converged=bool(reason > 0),
                          reason=_reason_name(reason), ksp_type=ksp.getType(), pc_type=ksp.getPC().getType(),
                          residual_norm=float(ksp.getResidualNorm()), setup=t1 - t0, solve=t2 - t1)
    finally:
        ksp.destroy()
    return x, info


def _owned_values(cloud: PointCloud, value: Any, what: str, *extra: Any) -> npt.NDArray[np.float64] | None:
    """A number, an array of owned values or a callable of the owned points (and ``extra``)."""
    n = cloud.n_owned
    if value is None:
        return None
    if callable(value):
        v = value(cloud.x[:n], *extra)
    else:
        v = value
    arr = np.asarray(v, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape[0] < n:
        raise ValueError(f"{what}: got {arr.shape[0]} values, the cloud owns {n} particles")
    return np.ascontiguousarray(arr[:n])


def _mask(cloud: PointCloud, spec: Any, what: str) -> npt.NDArray[np.bool_] | None:
    """Owned particles selected by ``spec``: None, "all", a side or list of sides, a mask, a callable."""
    n = cloud.n_owned
    if spec is None:
        return None
    if isinstance(spec, str) or (isinstance(spec, (list, tuple)) and spec and all(isinstance(s, str) for s in spec)):
        return np.asarray(cloud.boundary_mask(spec), bool)[:n].copy()
    if isinstance(spec, (list, tuple)) and not spec:
        return None
    m = np.asarray(spec(cloud.x[:n]) if callable(spec) else spec)
    if m.dtype != bool or m.shape[0] < n:
        raise ValueError(f"{what}: expected sides, a boolean mask over the {n} owned particles or a "
                         f"callable of the points returning one; got {m.dtype} of shape {m.shape}")
    return m[:n].copy()


class LinearProblem:
    """Meshless ``-div(m grad u) = q`` with Dirichlet and Neumann rows, assembled and solved with PETSc.

    Parameters
    ----------
    cloud : PointCloud, dolfinx Mesh or dolfinx FunctionSpace
        Particles; a mesh puts them at its vertices, a (scalar, P1 or DG0) function space at its dofs,
        and :meth:`solve` then returns a dolfinx ``Function`` on that space.
    mobility : number, array, (dim, dim) tensor, per-particle tensors, or a callable of points
        ``(n_local, gdim) -> values``, evaluated at every local particle (owned and ghosts).
    scheme : one of the isotropic schemes (``"m-sph"``, Eq. (4.44)...) or the tensor schemes
        (``"mmpfa"``, Scheme III ...); the isotropic ones need a scalar mobility.
    dirichlet, neumann : sides (``"all"``, ``"xmin"``, a list), a boolean mask over the owned
        particles, or a callable of the owned points returning one.
    dirichlet_values : number, owned values or callable ``g(x)``; default 0.
    neumann_values : number, owned values or callable ``g(x, normal)`` of the outward flux ``n.K grad u``.
    source : number, owned values or callable ``q(x)``; default 0.
    petsc_options : dict of PETSc options without the dash; default :data:`DEFAULT_PETSC_OPTIONS`.
    petsc_options_prefix : options prefix (default a unique ``meshless_linearproblem_N_``).
    kernel, gradient, smoothing_factor : the kernel, the kernel gradient (2.31)-(2.34), and ``f`` of
        ``h = f h_p`` for a cloud built from a mesh.
    dirichlet_diagonal : the Dirichlet rows' diagonal ``D`` (number or ``"auto"``).
    **scheme_options : passed to the assembler (``gamma_star_fallback``, ``normalization``,
        ``diagonal_mean``, ``diagonal_part``, ``allow_zero_rows``).

    Attributes (after :meth:`assemble`)
    ----------
    operator : the assembled operator (``A``, ``row_kind``, ``dirichlet_scale`` ...)
    A, b : the PETSc matrix and right-hand side
    solver : :class:`SolverInfo` of the last solve
    times : seconds of ``coefficient``, ``assemble``, ``rhs``, ``setup``, ``solve``
    """

    def __init__(self, cloud: Any, mobility: Any = 1.0, *, scheme: str = "m-sph", dirichlet: Any = None,
                 dirichlet_values: Any = 0.0, neumann: Any = None, neumann_values: Any = None,
                 source: Any = 0.0, petsc_options: dict[str, Any] | None = None,
                 petsc_options_prefix: str | None = None, kernel: str = "cubic", gradient: str = "standard",
                 smoothing_factor: float = 1.2, dirichlet_diagonal: float | str = "auto",
                 **scheme_options: Any) -> None:
        if scheme not in ISOTROPIC_SCHEMES and scheme not in TENSOR_SCHEMES:
            raise ValueError(f"unknown scheme {scheme!r}: choose one of "
                             f"{', '.join(list(ISOTROPIC_SCHEMES) + list(TENSOR_SCHEMES))}")
        self.cloud = self._as_cloud(cloud, smoothing_factor, kernel)
        self.scheme, self.kernel, self.gradient = scheme, kernel, gradient
        self._mobility = mobility
        self.dirichlet = _mask(self.cloud, dirichlet, "dirichlet")
        self.neumann = _mask(self.cloud, neumann, "neumann")
        if self.dirichlet is not None and self.neumann is not None:
            self.neumann &= ~self.dirichlet  # corners shared with a Dirichlet side are Dirichlet
        self.dirichlet_values, self.neumann_values, self.source = dirichlet_values, neumann_values, source
        self.petsc_options = dict(DEFAULT_PETSC_OPTIONS if petsc_options is None else petsc_options)
        self.prefix = petsc_options_prefix or f"meshless_linearproblem_{next(_counter)}_"
        self.dirichlet_diagonal = dirichlet_diagonal
        self.scheme_options = scheme_options
        self.operator: Any = None
        self.b: PETSc.Vec | None = None
        self.solver: SolverInfo | None = None
        self.times: dict[str, float] = {}

    @staticmethod
    def _as_cloud(obj: Any, smoothing_factor: float, kernel: str) -> PointCloud:
        if isinstance(obj, PointCloud):
            return obj
        from ..cloud import create_cloud_from_function_space, create_cloud_from_mesh
        from ..kernels import get_kernel

        support = get_kernel(kernel).support
        if hasattr(obj, "dofmap") and hasattr(obj, "mesh"):
            return create_cloud_from_function_space(obj, smoothing_factor, support)
        if hasattr(obj, "topology") and hasattr(obj, "geometry"):
            return create_cloud_from_mesh(obj, "vertices", smoothing_factor=smoothing_factor, kernel_support=support)
        raise TypeError(f"expected a PointCloud, a dolfinx mesh or function space, got {type(obj).__name__}")

    @property
    def A(self) -> PETSc.Mat:
        if self.operator is None:
            raise RuntimeError("LinearProblem: call assemble() or solve() first")
        return self.operator.A

    def mobility_values(self) -> Any:
        """The mobility at every local particle (a scalar stays a scalar)."""
        m = self._mobility
        if callable(m):
            m = m(self.cloud.x)
        m = np.asarray(m, dtype=float) if not np.isscalar(m) else float(m)
        if self.scheme in ISOTROPIC_SCHEMES and np.ndim(m) == 3:
            diag = np.einsum("nii->ni", m)
            iso = np.allclose(m, diag[:, :1, None] * np.eye(self.cloud.dim)[None], rtol=1e-14, atol=0.0)
            if not self.cloud.comm.allreduce(bool(iso), op=MPI.LAND):
                raise ValueError(f"scheme {self.scheme!r} needs a scalar mobility; this one is a tensor: "
                                 "use scheme = 'mmpfa'")
            m = diag[:, 0].copy()
        return m

    def assemble_operator(self, mobility: Any = None) -> Any:
        """Assemble the matrix (``mobility``: values at the local particles; default from the
        constructor's mobility)."""
        t0 = time.perf_counter()
        m = self.mobility_values() if mobility is None else mobility
        t1 = time.perf_counter()
        common = dict(kernel=self.kernel, gradient=self.gradient, dirichlet=self.dirichlet, neumann=self.neumann,
                      dirichlet_diagonal=self.dirichlet_diagonal)
        if self.scheme in TENSOR_SCHEMES:
            self.operator = assemble_mmpfa(self.cloud, m, scheme=self.scheme, **common, **self.scheme_options)
        else:
            self.operator = assemble_isotropic(self.cloud, m, scheme=self.scheme, **common, **self.scheme_options)
        self.times.update(coefficient=t1 - t0, assemble=time.perf_counter() - t1)
        return self.operator

    def assemble_rhs(self) -> PETSc.Vec:
        """The right-hand side of the rows (see the module notes); needs :meth:`assemble_operator`."""
        op = self.operator
        if op is None:
            raise RuntimeError("LinearProblem: assemble the operator before the right-hand side")
        t0 = time.perf_counter()
        c = self.cloud
        n = c.n_owned
        rhs = np.zeros(n)
        kind = np.asarray(op.row_kind)
        interior, drows, nrows = kind == 0, kind == 1, kind == 2
        q = _owned_values(c, self.source, "source")
        if q is not None:
            rhs[interior] = q[interior]
        msg = None
        if drows.any():
            g = _owned_values(c, self.dirichlet_values, "dirichlet_values")
            if g is not None:
                rhs[drows] = g[drows] * op.dirichlet_scale  # the Dirichlet rows are D u = D g
        if nrows.any():
            if self.neumann_values is None:
                msg = "neumann_values are needed: Neumann rows are set"
            else:
                g = _owned_values(c, self.neumann_values, "neumann_values", c.normal[:n])
                rhs[nrows] = g[nrows] / c.h[:n][nrows]  # rows of Eq. (4.85) are divided by h_I
        raise_collectively(c.comm, msg)
        if self.b is not None:
            self.b.destroy()
        self.b = create_vector(c.comm, rhs, c.n_global)
        self.times["rhs"] = time.perf_counter() - t0
        return self.b

    def assemble(self) -> tuple[PETSc.Mat, PETSc.Vec]:
        """Assemble the matrix and the right-hand side."""
        self.assemble_operator()
        return self.A, self.assemble_rhs()

    def solve(self, as_function: bool | None = None) -> Any:
        """Assemble (if not yet done) and solve; returns the owned values as a numpy array, or a
        dolfinx ``Function`` when the cloud came from a dolfinx mesh or function space (``as_function``
        = ``None``; ``False`` always gives the array)."""
        if self.operator is None:
            self.assemble_operator()
        if self.b is None:
            self.assemble_rhs()
        x, self.solver = solve_linear_system(self.A, self.b, self.petsc_options, self.prefix)
        self.times.update(setup=self.solver["setup"], solve=self.solver["solve"])
        try:
            if as_function is not False and self.cloud.origin.get("space") is not None:
                from ..cloud import to_function

                return to_function(self.cloud, x)
            return np.array(x.getArray(readonly=True), copy=True)
        finally:
            x.destroy()

    def destroy(self) -> None:
        """Free the PETSc matrix and vector."""
        if self.b is not None:
            self.b.destroy()
            self.b = None
        if self.operator is not None:
            self.operator.destroy()
            self.operator = None

    def __enter__(self) -> "LinearProblem":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.destroy()

