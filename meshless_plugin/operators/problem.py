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
an option PETSc did not use raises ``ValueError`` naming it. :func:`check_petsc_options` tries the
options on a small system first (before any assembly), so that a bad type, a bad value or a typo is
refused naming the ``[solver]`` key instead of after a long solve.

Bounded and checked solves (:func:`solve_linear_system`): the KSP always has a maximum iteration
count (``ksp_max_it``, default :data:`DEFAULT_MAX_IT`); :func:`set_time_limit` sets a wall-clock limit
and :func:`request_stop` (a signal handler's call) stops a running KSP at its next iteration on every
rank together (raising :class:`RunStopped`); Krylov methods and factorisations for symmetric matrices
(``cg``, ``minres``, ``icc``, ``cholesky`` ...) are refused on a matrix that is not symmetric. After
the solve the record holds the true residual ``||b - A x|| / ||b||`` and ``checks``: ``converged``
(the KSP's reason), ``residual`` (true residual within :func:`residual_tolerance`) and ``finite``
(every entry of ``x``); ``credible`` is their conjunction.
"""

from __future__ import annotations

import itertools
import math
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

__all__ = ["LinearProblem", "SolverInfo", "solve_linear_system", "DEFAULT_PETSC_OPTIONS", "DEFAULT_MAX_IT",
           "check_petsc_options", "set_time_limit", "request_stop", "RunStopped", "residual_tolerance",
           "SYMMETRIC_KSP", "SYMMETRIC_PC"]

#: solver used when none is given: GMRES + BoomerAMG to a tight tolerance
DEFAULT_PETSC_OPTIONS = {"ksp_type": "gmres", "ksp_gmres_restart": 200, "pc_type": "hypre",
                         "pc_hypre_type": "boomeramg", "ksp_rtol": 1e-10, "ksp_atol": 1e-50, "ksp_max_it": 2000}

_counter = itertools.count()

#: iteration bound of a KSP whose options give no ``ksp_max_it``
DEFAULT_MAX_IT = 10000
#: Krylov methods and preconditioners that assume a symmetric matrix
SYMMETRIC_KSP = ("cg", "pipecg", "pipecgrr", "groppcg", "nash", "stcg", "gltr", "qcg", "minres", "symmlq", "cr",
                 "pipecr")
SYMMETRIC_PC = ("icc", "cholesky")


class RunStopped(RuntimeError):
    """A solve stopped by a signal or the wall-clock limit; ``reason`` says which ("SIGINT", "SIGTERM",
    "time limit")."""

    def __init__(self, reason: str) -> None:
        super().__init__(f"the run was stopped: {reason}")
        self.reason = reason


_STOP: dict[str, Any] = {"reason": None, "deadline": None, "in_solve": 0}


def set_time_limit(seconds: float | None) -> None:
    """A wall-clock limit for the solves from now on (``None``: none). A KSP that passes it stops at
    its next iteration on every rank (:class:`RunStopped` with reason ``"time limit"``)."""
    _STOP["deadline"] = None if seconds is None else time.monotonic() + float(seconds)


def request_stop(reason: str) -> bool:
    """Ask the running solve to stop (from a signal handler). Returns ``True`` when a KSP is running
    and will stop itself at its next iteration, ``False`` when none runs (the caller raises)."""
    _STOP["reason"] = reason
    return _STOP["in_solve"] > 0


def _stop_reason(comm: Any) -> str | None:
    """The stop reason agreed by every rank (``None``: go on)."""
    local = _STOP["reason"]
    if local is None and _STOP["deadline"] is not None and time.monotonic() > _STOP["deadline"]:
        local = "time limit"
    if comm.size == 1:
        return local
    reasons = [r for r in comm.allgather(local) if r]
    return reasons[0] if reasons else None


def residual_tolerance(rtol: float, ksp_type: str) -> float:
    """The largest true relative residual ``||b - A x|| / ||b||`` that counts as solved: 100 times the
    KSP's ``rtol`` (``preonly``: a direct solve, 1e-8), at least 1e-8."""
    return 1e-8 if ksp_type == "preonly" else max(100.0 * float(rtol), 1e-8)


def _petsc_message(err: Exception) -> str:
    """The reason line of a PETSc error (not its call stack)."""
    lines = [ln.split("] ", 1)[-1].strip() for ln in str(err).splitlines()[1:]]
    text = [ln for ln in lines if ln and "() at " not in ln and not ln.startswith("See ")]
    code = str(err).splitlines()[0] if str(err) else type(err).__name__
    return f"{'; '.join(text[:2]) or 'PETSc error'} ({code})"


def _probe(options: dict[str, Any], prefix: str) -> str | None:
    """Set up and run a KSP with ``options`` on a small SPD tridiagonal system (this rank only):
    ``None`` if PETSc takes them, else PETSc's reason."""
    n = 8
    A = PETSc.Mat().createAIJ([n, n], nnz=3, comm=PETSc.COMM_SELF)
    for i in range(n):
        A.setValue(i, i, 2.0)
        if i:
            A.setValue(i, i - 1, -1.0)
            A.setValue(i - 1, i, -1.0)
    A.assemble()
    b, x = A.createVecLeft(), A.createVecRight()
    b.set(1.0)
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    try:
        with pushed_options(prefix, options):
            ksp.setOptionsPrefix(prefix)
            ksp.setOperators(A)
            ksp.setFromOptions()
            ksp.setTolerances(max_it=min(ksp.getTolerances()[3], 20))  # a probe, not a solve
            if str(options.get("pc_type", "")) != "python":  # a python PC may need more than a matrix
                ksp.setUp()
                ksp.solve(b, x)
        return None
    except PETSc.Error as err:
        return _petsc_message(err)
    finally:
        for o in (ksp, A, b, x):
            o.destroy()


def check_petsc_options(options: dict[str, Any] | None, comm: Any = None, prefix: str = "meshless_check_") -> None:
    """Refuse (``ValueError`` on every rank, naming the ``[solver]`` key) PETSc options that PETSc does
    not take: an unknown type or a bad value (found by trying them one by one on a small system), or
    an option nobody reads (a typo). Cheap; meant to run before any assembly."""
    from .._parallel import as_comm

    comm = as_comm(comm)
    opts = dict(DEFAULT_PETSC_OPTIONS if options is None else options)
    msg = None
    if _probe(opts, prefix) is not None:
        order = sorted(opts, key=lambda k: (k != "ksp_type", k != "pc_type"))
        tried: dict[str, Any] = {}
        for k in order:
            tried[k] = opts[k]
            why = _probe(tried, prefix)
            if why is not None:
                msg = f"[solver] {k} = {opts[k]!r}: PETSc does not take it: {why}"
                break
        else:
            msg = f"[solver] PETSc does not take these options together: {_probe(opts, prefix)}"
    elif str(opts.get("pc_type", "")) != "python":
        with pushed_options(prefix, opts):
            A = PETSc.Mat().createAIJ([2, 2], nnz=1, comm=PETSc.COMM_SELF)
            A.setValue(0, 0, 1.0)
            A.setValue(1, 1, 1.0)
            A.assemble()
            b, x = A.createVecLeft(), A.createVecRight()
            ksp = PETSc.KSP().create(PETSc.COMM_SELF)
            try:
                ksp.setOptionsPrefix(prefix)
                ksp.setOperators(A)
                ksp.setFromOptions()
                ksp.setTolerances(max_it=min(ksp.getTolerances()[3], 20))
                ksp.setUp()
                ksp.solve(b, x)
                unused = unused_options(prefix, opts)
            except PETSc.Error:
                unused = None
            finally:
                for o in (ksp, A, b, x):
                    o.destroy()
        if unused:
            msg = (f"[solver] unknown or unused PETSc option(s): {', '.join(unused)} "
                   f"(ksp_type = {opts.get('ksp_type', 'default')}, pc_type = {opts.get('pc_type', 'default')})")
    raise_collectively(comm, msg)


class SolverInfo(dict):
    """What the KSP did: ``iterations``, ``converged``, ``reason`` (name), ``ksp_type``, ``pc_type``,
    ``residual_norm``, and the seconds ``setup`` and ``solve``."""


def _reason_name(reason: int) -> str:
    return next((k for k, v in vars(PETSc.KSP.ConvergedReason).items()
                 if isinstance(v, int) and v == reason and not k.startswith("_")), str(reason))


def solve_linear_system(A: PETSc.Mat, b: PETSc.Vec, petsc_options: dict[str, Any] | None = None,
                        prefix: str = "meshless_") -> tuple[PETSc.Vec, SolverInfo]:
    """Solve ``A x = b`` with a KSP configured from ``petsc_options`` under ``prefix``.

    Returns the solution vector (the caller destroys it) and a :class:`SolverInfo` with the checks of
    the module notes (``true_residual``, ``residual_tolerance``, ``max_it``, ``checks``, ``credible``).
    Options are removed from the database afterwards; options PETSc did not use raise ``ValueError``,
    as do symmetric methods on a non-symmetric matrix; a signal or the wall-clock limit raises
    :class:`RunStopped` on every rank.
    """
    comm = A.getComm().tompi4py()
    options = dict(DEFAULT_PETSC_OPTIONS if petsc_options is None else petsc_options)
    ktype, ptype = str(options.get("ksp_type", "gmres")), str(options.get("pc_type", ""))
    msg = None
    if ktype in SYMMETRIC_KSP or ptype in SYMMETRIC_PC:
        tol = 1e-10 * max(A.norm(PETSc.NormType.INFINITY), 1e-300)
        if not A.isSymmetric(tol):
            msg = (f"[solver] ksp_type = {ktype!r}, pc_type = {ptype or 'default'!r}: "
                   f"{ktype if ktype in SYMMETRIC_KSP else ptype} needs a symmetric matrix and this one is not "
                   "(the meshless rows, and Dirichlet rows next to them, are not symmetric): use ksp_type = "
                   "'gmres' or 'bcgs' with pc_type 'hypre', 'ilu' or 'lu'")
    raise_collectively(comm, msg)
    reason0 = _stop_reason(comm)
    if reason0:
        raise RunStopped(reason0)
    x = A.createVecRight()
    ksp = PETSc.KSP().create(comm)
    stopped: list[str] = []

    def monitor(k: Any, it: int, rnorm: float) -> None:
        why = _stop_reason(comm)
        if why:
            stopped.append(why)
            raise RunStopped(why)

    try:
        with pushed_options(prefix, options):
            ksp.setOptionsPrefix(prefix)
            ksp.setOperators(A)
            ksp.setFromOptions()
            if "ksp_max_it" not in options:  # not through the database: preonly would leave it unused
                ksp.setTolerances(max_it=DEFAULT_MAX_IT)
            ksp.setMonitor(monitor)
            t0 = time.perf_counter()
            _STOP["in_solve"] += 1
            try:
                ksp.setUp()
                t1 = time.perf_counter()
                ksp.solve(b, x)
            except PETSc.Error as err:
                if stopped:
                    raise RunStopped(stopped[0]) from None
                raise RuntimeError(f"[solver] PETSc failed in the solve (ksp_type = {ktype}, pc_type = "
                                   f"{ptype or 'default'}): {_petsc_message(err)}") from None
            finally:
                _STOP["in_solve"] -= 1
            t2 = time.perf_counter()
            unused = unused_options(prefix, options)  # after the solve: -ksp_view etc. count too
        if unused:
            raise ValueError(f"[solver] unknown or unused PETSc option(s): {', '.join(unused)} "
                             f"(ksp_type = {options.get('ksp_type', 'default')}, "
                             f"pc_type = {options.get('pc_type', 'default')})")
        reason = int(ksp.getConvergedReason())
        rtol, atol, _, max_it = ksp.getTolerances()
        r = b.duplicate()
        A.mult(x, r)
        r.aypx(-1.0, b)  # r = b - A x
        rn, bn = r.norm(), b.norm()
        r.destroy()
        true_rel = rn / bn if bn > 0 else rn
        xmin, xmax = x.min()[1], x.max()[1]
        tol = residual_tolerance(rtol, ksp.getType())
        checks = {"converged": bool(reason > 0), "finite": bool(math.isfinite(xmin) and math.isfinite(xmax)),
                  "residual": bool(math.isfinite(true_rel) and (true_rel <= tol or rn <= 100.0 * atol))}
        info = SolverInfo(iterations=int(ksp.getIterationNumber()), converged=bool(reason > 0),
                          reason=_reason_name(reason), ksp_type=ksp.getType(), pc_type=ksp.getPC().getType(),
                          residual_norm=float(ksp.getResidualNorm()), true_residual=float(true_rel),
                          residual_tolerance=float(tol), max_it=int(max_it), checks=checks,
                          credible=all(checks.values()), setup=t1 - t0, solve=t2 - t1)
    except BaseException:
        x.destroy()
        raise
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

    Attributes
    ----------
    operator : the assembled operator (``A``, ``row_kind``, ``dirichlet_scale`` ...), set by :meth:`assemble`
    A, b : the PETSc matrix and right-hand side, set by :meth:`assemble`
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
        if msg is None:
            bad = np.flatnonzero(~np.isfinite(rhs))
            if bad.size:
                I = int(bad[0])
                what = {0: "source", 1: "dirichlet_values", 2: "neumann_values"}[int(kind[I])]
                msg = (f"{what} is not finite at particle {int(c.global_index[I])}"
                       f" at {c.x[I].tolist()}; {bad.size} particle(s) affected")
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
        if self.dirichlet is not None:
            nd = self.cloud.comm.allreduce(int(np.count_nonzero(np.asarray(self.operator.row_kind) == 1)))
            if nd == 0:
                raise ValueError("dirichlet: no particle lies on the Dirichlet sides (0 Dirichlet rows), so the "
                                 "problem is singular; put particles on them or choose other sides")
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

