"""Finite-element references through dolfinx: Lagrange P1/P2 and mixed Raviart-Thomas/DG.

Both solve ``-div(K grad u) = f`` (Eq. (4.3) of [Thesis]_ with ``M = K``; in mixed form Eqs. (4.6)-(4.7),
``v + K grad u = 0, div v = f``) with Dirichlet data ``u = g`` and Neumann data ``n . K grad u = q`` on
box sides (or facet tags). The linear systems go through :class:`dolfinx.fem.petsc.LinearProblem`,
with the KSP under a caller-given options prefix.

Data may be given as

* numbers or UFL expressions (used as they are);
* NumPy callables of points ``x`` ``(m, gdim)`` (``g(x)``, ``f(x)``, ``q(x, n)`` as for the finite-volume
  references): ``g`` is interpolated into the solution space, ``f`` and ``q`` into Lagrange spaces of
  degree ``degree + 2``; ``n`` is the side's outward unit normal (box sides only; on an integer facet
  tag a callable ``q`` is called with ``ufl.SpatialCoordinate`` and ``ufl.FacetNormal`` and must
  return a UFL expression).

``K`` is a number, a constant ``(dim, dim)`` array, a UFL expression / Function (e.g. from
:func:`create_dg0_tensor`), a per-cell array indexed by the mesh's ``original_cell_index`` (the input
order of the cells, e.g. grid cell numbers), or a callable of cell midpoints (giving a cell-wise
constant tensor, as the finite-volume schemes see it).

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np
import numpy.typing as npt
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import raise_collectively
from .grids import SIDE_NAMES
from .tensors import as_cell_tensors

__all__ = [
    "FEMResult",
    "cell_midpoint_values",
    "create_dg0_tensor",
    "l2_error",
    "neumann_terms",
    "side_facets",
    "solve_fem",
    "solve_mixed_rt",
]

DEFAULT_FEM_OPTIONS: dict[str, Any] = {
    "ksp_type": "cg",
    "pc_type": "hypre",
    "ksp_rtol": 1e-12,
    "ksp_atol": 1e-14,
}
DEFAULT_MIXED_OPTIONS: dict[str, Any] = {
    "ksp_type": "preonly",
    "pc_type": "lu",
    "pc_factor_mat_solver_type": "mumps",
}


@dataclass
class FEMResult:
    """Solution and solver record of a dolfinx reference solve.

    Attributes
    ----------
    u : dolfinx.fem.Function
        Pressure (for the mixed method the collapsed DG part).
    flux : dolfinx.fem.Function or None
        The RT flux ``v = -K grad u`` (mixed method only).
    cell_ids : (n_owned,) int array
        ``original_cell_index`` of the owned cells.
    cell_centres, cell_values : arrays
        Owned cells' midpoints ``(n_owned, gdim)`` and ``u`` there.
    dof_coordinates, dof_values : arrays
        Owned dofs of ``u`` (for P1 these are the mesh vertices).
    timings : dict
        Seconds: ``forms`` (form compilation, matrix creation), ``assemble``, ``setup`` (KSP/PC set-up),
        ``solve``.
    iterations, converged_reason : int
        From the KSP.
    num_dofs : int
        Global size of the linear system.
    """

    u: Any
    flux: Any
    cell_ids: npt.NDArray[np.int64]
    cell_centres: npt.NDArray[np.float64]
    cell_values: npt.NDArray[np.float64]
    dof_coordinates: npt.NDArray[np.float64]
    dof_values: npt.NDArray[np.float64]
    timings: dict[str, float] = field(default_factory=dict)
    iterations: int = 0
    converged_reason: int = 0
    num_dofs: int = 0


def _ufl() -> Any:
    import ufl

    return ufl


def _is_ufl(obj: Any) -> bool:
    ufl = _ufl()
    return isinstance(obj, (ufl.core.expr.Expr,))


def create_dg0_tensor(mesh: Any, K: Any, check: bool = True) -> Any:
    """Cell-wise constant ``(dim, dim)`` tensor Function.

    Parameters
    ----------
    mesh : dolfinx.mesh.Mesh
    K : array or callable
        Per-cell values indexed by ``mesh.topology.original_cell_index`` (any form accepted by
        :func:`~meshless_plugin.reference.tensors.as_cell_tensors`), or ``K(x)`` of cell midpoints.
    check : bool
        Reject non-SPD / NaN tensors, naming the (original) cell.
    """
    import dolfinx.fem
    import dolfinx.mesh

    tdim = mesh.topology.dim
    gdim = mesh.geometry.dim
    imap = mesh.topology.index_map(tdim)
    nk = imap.size_local + imap.num_ghosts
    orig = np.asarray(mesh.topology.original_cell_index, dtype=np.int64)[:nk]
    if callable(K) or np.ndim(K) == 0 or np.shape(K) in ((gdim, gdim), (gdim,)):
        xc = dolfinx.mesh.compute_midpoints(mesh, tdim, np.arange(nk, dtype=np.int32))[:, :gdim]
        Kc = as_cell_tensors(K, nk, gdim, x=xc, comm=mesh.comm, cell_ids=orig, check=check)
    else:
        a = np.asarray(K, dtype=np.float64)
        ok = a.ndim >= 1 and a.shape[0] > (orig.max() if len(orig) else -1)
        raise_collectively(
            mesh.comm,
            None if ok else f"per-cell K has {a.shape[0] if a.ndim else 0} rows but the mesh has cells up to "
            f"original index {int(orig.max()) if len(orig) else 0}",
        )
        Kc = as_cell_tensors(a[orig], nk, gdim, comm=mesh.comm, cell_ids=orig, check=check)
    V = dolfinx.fem.functionspace(mesh, ("DG", 0, (gdim, gdim)))
    Kf = dolfinx.fem.Function(V, name="K")
    dofs = V.dofmap.list[:, 0]
    Kf.x.array.reshape(-1, gdim * gdim)[dofs] = Kc.reshape(nk, gdim * gdim)
    Kf.x.scatter_forward()
    return Kf


def _coefficient(mesh: Any, K: Any) -> Any:
    ufl = _ufl()
    import dolfinx.fem

    gdim = mesh.geometry.dim
    if _is_ufl(K):
        return K
    if np.ndim(K) == 0 and not callable(K):
        ok = bool(np.isfinite(K) and K > 0)
        raise_collectively(mesh.comm, None if ok else f"scalar K must be > 0, got {K}")
        return dolfinx.fem.Constant(mesh, PETSc.ScalarType(K)) * ufl.Identity(gdim)
    if not callable(K) and np.shape(K) == (gdim, gdim):
        as_cell_tensors(np.asarray(K, float), 1, gdim, comm=mesh.comm)  # SPD check
        return dolfinx.fem.Constant(mesh, np.asarray(K, dtype=PETSc.ScalarType))
    return create_dg0_tensor(mesh, K)


def _box_bounds(mesh: Any) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    gdim = mesh.geometry.dim
    x = mesh.geometry.x[:, :gdim]
    lo, hi = np.empty(gdim), np.empty(gdim)
    xmin = x.min(axis=0) if len(x) else np.full(gdim, np.inf)
    xmax = x.max(axis=0) if len(x) else np.full(gdim, -np.inf)
    mesh.comm.Allreduce(np.ascontiguousarray(xmin), lo, op=MPI.MIN)
    mesh.comm.Allreduce(np.ascontiguousarray(xmax), hi, op=MPI.MAX)
    return lo, hi


def side_facets(mesh: Any, key: Any, facet_tags: Any, kind: str) -> tuple[npt.NDArray[np.int32], Any]:
    """Facets of a box side (name) or facet tag (int), and the side's outward normal (None for tags).

    Parameters
    ----------
    mesh : dolfinx.mesh.Mesh
    key : str or int
        A box side name (``"xmin"``, ..., ``"zmax"``, the sides of the mesh's bounding box) or an
        integer tag of ``facet_tags``.
    facet_tags : dolfinx.mesh.MeshTags or None
        Needed for integer keys.
    kind : str
        ``"dirichlet"`` or ``"neumann"``, only for the error messages.

    Returns
    -------
    facets : (m,) int32 array
        Local indices of the side's facets on this rank.
    normal : (gdim,) array or None
        The outward unit normal of a box side; ``None`` for a facet tag.

    Raises
    ------
    ValueError
        Collectively, for an unknown side name, an integer key without ``facet_tags`` or a key of
        another type.
    """
    import dolfinx.mesh

    tdim, gdim = mesh.topology.dim, mesh.geometry.dim
    names = SIDE_NAMES[: 2 * gdim]
    msg = None
    if isinstance(key, str):
        if key not in names:
            msg = f"unknown {kind} boundary side {key!r}: choose from {', '.join(names)} or a facet tag"
    elif isinstance(key, (int, np.integer)) and not isinstance(key, bool):
        if facet_tags is None:
            msg = f"{kind} boundary key {key} is a facet tag but no facet_tags were given"
    else:
        msg = f"{kind} boundary key {key!r} must be a side name ({', '.join(names)}) or an int facet tag"
    raise_collectively(mesh.comm, msg)
    if isinstance(key, str):
        s = SIDE_NAMES.index(key)
        a, high = s // 2, s % 2
        lo, hi = _box_bounds(mesh)
        val = hi[a] if high else lo[a]
        tol = 1e-10 * float(np.max(hi - lo))
        facets = dolfinx.mesh.locate_entities_boundary(mesh, tdim - 1, lambda x: np.abs(x[a] - val) <= tol)
        n = np.zeros(gdim)
        n[a] = 1.0 if high else -1.0
        return facets.astype(np.int32), n
    return facet_tags.find(int(key)).astype(np.int32), None


def _np_interp(fun: Callable[..., Any], gdim: int, *extra: Any) -> Callable[[npt.NDArray[np.float64]], Any]:
    def f(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        pts = x[:gdim].T
        args = [np.broadcast_to(e, (pts.shape[0], len(e))) for e in extra]
        return np.broadcast_to(np.asarray(fun(pts, *args), dtype=np.float64), (pts.shape[0],)).copy()

    return f


def _scalar_data(mesh: Any, data: Any, degree: int, n: Any = None, ufl_args: tuple[Any, ...] = ()) -> Any:
    """UFL form of source/Neumann data (see module notes)."""
    import dolfinx.fem

    gdim = mesh.geometry.dim
    if _is_ufl(data):
        return data
    if not callable(data):
        return dolfinx.fem.Constant(mesh, PETSc.ScalarType(float(data)))
    if n is None and ufl_args:
        return data(*ufl_args)
    Q = dolfinx.fem.functionspace(mesh, ("Lagrange", degree + 2))
    fh = dolfinx.fem.Function(Q)
    fh.interpolate(_np_interp(data, gdim, *(() if n is None else (n,))))
    return fh


def cell_midpoint_values(
    mesh: Any, expr: Any
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(original cell ids, midpoints, values)`` of a scalar UFL expression at the owned cells' midpoints."""
    import basix
    import dolfinx.fem
    import dolfinx.mesh

    tdim, gdim = mesh.topology.dim, mesh.geometry.dim
    nown = mesh.topology.index_map(tdim).size_local
    cells = np.arange(nown, dtype=np.int32)
    ref = basix.geometry(mesh.basix_cell()).mean(axis=0)[None, :]
    e = dolfinx.fem.Expression(expr, ref)
    vals = e.eval(mesh, cells).reshape(nown, -1)[:, 0] if nown else np.zeros(0)
    xc = dolfinx.mesh.compute_midpoints(mesh, tdim, cells)[:, :gdim]
    orig = np.asarray(mesh.topology.original_cell_index, dtype=np.int64)[:nown]
    return orig, xc, vals


def _solve(problem: Any, options: dict[str, Any], prefix: str) -> dict[str, Any]:
    """Assemble and solve a LinearProblem step by step, with timings, under the options prefix."""
    import dolfinx.fem.petsc as fp
    import dolfinx.la

    opts = PETSc.Options()
    for k, v in options.items():
        opts[f"{prefix}{k}"] = v
    ksp, A, b = problem.solver, problem.A, problem.b
    x = dolfinx.la.create_petsc_vector_wrap(problem.u.x)
    try:
        ksp.setOptionsPrefix(prefix)
        ksp.setFromOptions()
        t0 = time.perf_counter()
        A.zeroEntries()
        fp.assemble_matrix(A, problem.a, bcs=problem.bcs)
        A.assemble()
        with b.localForm() as bl:
            bl.set(0.0)
        fp.assemble_vector(b, problem.L)
        fp.apply_lifting(b, [problem.a], bcs=[problem.bcs])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fp.set_bc(b, problem.bcs)
        t1 = time.perf_counter()
        ksp.setUp()
        t2 = time.perf_counter()
        ksp.solve(b, x)
        t3 = time.perf_counter()
        problem.u.x.scatter_forward()
        info = {
            "assemble": t1 - t0,
            "setup": t2 - t1,
            "solve": t3 - t2,
            "iterations": ksp.getIterationNumber(),
            "converged_reason": int(ksp.getConvergedReason()),
            "num_dofs": A.getSize()[0],
        }
    finally:
        for k in options:
            opts.delValue(f"{prefix}{k}")
        x.destroy()
        ksp.destroy()
        A.destroy()
        b.destroy()
    reason = info["converged_reason"]
    raise_collectively(
        problem.u.function_space.mesh.comm,
        f"KSP '{prefix}' diverged with reason {reason}" if reason < 0 else None,
        RuntimeError,
    )
    return info


def solve_fem(
    mesh: Any,
    K: Any,
    dirichlet: Mapping[Any, Any] | None = None,
    neumann: Mapping[Any, Any] | None = None,
    source: Any = None,
    degree: int = 1,
    facet_tags: Any = None,
    petsc_options: dict[str, Any] | None = None,
    petsc_options_prefix: str = "reference_fem_",
) -> FEMResult:
    """Lagrange P``degree`` (Q``degree`` on quadrilaterals/hexahedra) solution of ``-div(K grad u) = f``.

    Weak form: ``(K grad u, grad v) = (f, v) + <q, v>_N``, ``u = g`` on Dirichlet sides.

    Parameters
    ----------
    mesh : dolfinx.mesh.Mesh
        Any cell type (e.g. :func:`~meshless_plugin.reference.grids.grid_to_dolfinx` or
        ``dolfinx.mesh.create_rectangle``).
    K, dirichlet, neumann, source :
        See the module notes; ``dirichlet`` maps sides to ``g``, ``neumann`` to ``q(x, n)``.
    degree : int
        Polynomial degree (1 or 2 usually).
    facet_tags : dolfinx.mesh.MeshTags, optional
        For integer boundary keys.
    petsc_options : dict, optional
        KSP/PC options (default CG + BoomerAMG, rtol 1e-12), set under ``petsc_options_prefix`` and
        removed again afterwards.
    petsc_options_prefix : str

    Returns
    -------
    FEMResult
        The PETSc matrix, vectors and KSP are destroyed before returning.
    """
    ufl = _ufl()
    import dolfinx.fem
    import dolfinx.fem.petsc as fp

    t0 = time.perf_counter()
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    Kx = _coefficient(mesh, K)
    a = ufl.inner(Kx * ufl.grad(u), ufl.grad(v)) * ufl.dx
    L = _scalar_data(mesh, 0.0 if source is None else source, degree) * v * ufl.dx
    bcs = []
    tdim = mesh.topology.dim
    for key, g in (dirichlet or {}).items():
        facets, _ = side_facets(mesh, key, facet_tags, "dirichlet")
        dofs = dolfinx.fem.locate_dofs_topological(V, tdim - 1, facets)
        gh = dolfinx.fem.Function(V)
        if callable(g):
            gh.interpolate(_np_interp(g, mesh.geometry.dim))
        else:
            gh.x.array[:] = float(g)
        bcs.append(dolfinx.fem.dirichletbc(gh, dofs))
    L = L + neumann_terms(mesh, neumann, facet_tags, degree, v)
    problem = fp.LinearProblem(a, L, bcs=bcs)
    t1 = time.perf_counter()
    options = dict(DEFAULT_FEM_OPTIONS if petsc_options is None else petsc_options)
    info = _solve(problem, options, petsc_options_prefix)
    uh = problem.u
    ids, xc, vals = cell_midpoint_values(mesh, uh)
    nown = V.dofmap.index_map.size_local
    return FEMResult(
        u=uh,
        flux=None,
        cell_ids=ids,
        cell_centres=xc,
        cell_values=vals,
        dof_coordinates=V.tabulate_dof_coordinates()[:nown, : mesh.geometry.dim],
        dof_values=uh.x.array[:nown].copy(),
        timings={"forms": t1 - t0, "assemble": info["assemble"], "setup": info["setup"], "solve": info["solve"]},
        iterations=info["iterations"],
        converged_reason=info["converged_reason"],
        num_dofs=info["num_dofs"],
    )


def neumann_terms(mesh: Any, neumann: Mapping[Any, Any] | None, facet_tags: Any, degree: int, v: Any) -> Any:
    """``sum_sides <q, v>``, the Neumann term of the weak form of Eq. (4.3), as a UFL form.

    Parameters
    ----------
    mesh : dolfinx.mesh.Mesh
    neumann : dict or None
        ``{side: q}``, side a box side name or facet tag (see :func:`side_facets`), ``q`` the
        inflow flux density ``n . K grad u`` in any form of the module notes (a number, a UFL
        expression, or a callable ``q(x, n)``).
    facet_tags : dolfinx.mesh.MeshTags or None
    degree : int
        Degree of the solution space; a callable ``q`` is interpolated into Lagrange degree
        ``degree + 2``.
    v : ufl.Argument
        The test function.

    Returns
    -------
    ufl.Form or int
        The form, or ``0`` if there is no Neumann data.
    """
    ufl = _ufl()
    import dolfinx.mesh

    if not neumann:
        return 0
    tdim = mesh.topology.dim
    keys, facets_all, values = list(neumann.keys()), [], []
    for i, key in enumerate(keys):
        facets, _ = side_facets(mesh, key, facet_tags, "neumann")
        facets_all.append(facets)
        values.append(np.full(len(facets), i + 1, np.int32))
    fac = np.concatenate(facets_all)
    val = np.concatenate(values)
    order = np.argsort(fac, kind="stable")
    fac, idx = np.unique(fac[order], return_index=True)
    tags = dolfinx.mesh.meshtags(mesh, tdim - 1, fac.astype(np.int32), val[order][idx])
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=tags)
    form = 0
    X, Nf = ufl.SpatialCoordinate(mesh), ufl.FacetNormal(mesh)
    for i, key in enumerate(keys):
        _, n = side_facets(mesh, key, facet_tags, "neumann")
        qh = _scalar_data(mesh, neumann[key], degree, n=n, ufl_args=(X, Nf))
        form = form + qh * v * ds(i + 1)
    return form


def solve_mixed_rt(
    mesh: Any,
    K: Any,
    dirichlet: Mapping[Any, Any] | None = None,
    neumann: Mapping[Any, Any] | None = None,
    source: Any = None,
    degree: int = 1,
    facet_tags: Any = None,
    petsc_options: dict[str, Any] | None = None,
    petsc_options_prefix: str = "reference_rt_",
) -> FEMResult:
    """Mixed Raviart-Thomas RT``degree`` / DG``degree-1`` solution of Eqs. (4.6)-(4.7).

    Find ``(v, u)`` with ``(K^{-1} v, w) - (u, div w) = -<g, w.n>_D`` and ``-(div v, p) = -(f, p)``;
    ``v . n = -q`` is imposed essentially on Neumann sides (box sides with callables or numbers) and
    ``v . n = 0`` on boundary facets in neither dict.

    Parameters
    ----------
    As :func:`solve_fem`; the default solver is MUMPS LU (the system is a symmetric saddle point).

    Returns
    -------
    FEMResult
        ``u`` is the DG pressure (cell values are exact DG0 values for ``degree=1``), ``flux`` the RT flux.
    """
    ufl = _ufl()
    import basix.ufl
    import dolfinx.fem
    import dolfinx.fem.petsc as fp
    import dolfinx.mesh

    t0 = time.perf_counter()
    tdim, gdim = mesh.topology.dim, mesh.geometry.dim
    cell = mesh.basix_cell()
    rt = basix.ufl.element("RT", cell, degree)
    dg = basix.ufl.element("DG", cell, degree - 1)
    W = dolfinx.fem.functionspace(mesh, basix.ufl.mixed_element([rt, dg]))
    sigma, u = ufl.TrialFunctions(W)
    tau, v = ufl.TestFunctions(W)
    Kx = _coefficient(mesh, K)
    Kinv = ufl.inv(Kx)
    a = (ufl.inner(Kinv * sigma, tau) - u * ufl.div(tau) - ufl.div(sigma) * v) * ufl.dx
    L = -_scalar_data(mesh, 0.0 if source is None else source, degree) * v * ufl.dx
    # Dirichlet (natural): -<g, tau.n>_D
    nf = ufl.FacetNormal(mesh)
    mesh.topology.create_connectivity(tdim - 1, tdim)
    ext = dolfinx.mesh.exterior_facet_indices(mesh.topology)
    dir_facets = []
    if dirichlet:
        keys = list(dirichlet.keys())
        facs, vals = [], []
        for i, key in enumerate(keys):
            f, _ = side_facets(mesh, key, facet_tags, "dirichlet")
            facs.append(f)
            vals.append(np.full(len(f), i + 1, np.int32))
        fac = np.concatenate(facs)
        val = np.concatenate(vals)
        fac, idx = np.unique(fac, return_index=True)
        dir_facets.append(fac)
        tags = dolfinx.mesh.meshtags(mesh, tdim - 1, fac.astype(np.int32), val[idx])
        ds = ufl.Measure("ds", domain=mesh, subdomain_data=tags)
        for i, key in enumerate(keys):
            g = dirichlet[key]
            gu = _scalar_data(mesh, g, degree)
            L = L - gu * ufl.inner(tau, nf) * ds(i + 1)
    # essential flux conditions on the rest of the boundary
    Vs, _ = W.sub(0).collapse()
    bcs = []
    dfac = np.concatenate(dir_facets) if dir_facets else np.zeros(0, np.int32)
    taken = np.isin(ext, dfac)
    msg = None
    for key, q in (neumann or {}).items():
        facets, n = side_facets(mesh, key, facet_tags, "neumann")
        facets = facets[~np.isin(facets, dfac)]
        if n is None:
            msg = f"solve_mixed_rt: Neumann data on facet tag {key} is not supported (box sides only)"
            break
        taken |= np.isin(ext, facets)
        sn = dolfinx.fem.Function(Vs)
        if callable(q):
            qf = _np_interp(q, gdim, n)
            sn.interpolate(lambda x, qf=qf, n=n: -qf(x)[None, :] * n[:, None])
        else:
            sn.interpolate(lambda x, q=float(q), n=n: np.tile(-q * n[:, None], (1, x.shape[1])))
        dofs = dolfinx.fem.locate_dofs_topological((W.sub(0), Vs), tdim - 1, facets)
        bcs.append(dolfinx.fem.dirichletbc(sn, dofs, W.sub(0)))
    raise_collectively(mesh.comm, msg, NotImplementedError)
    rest = ext[~taken]
    zero = dolfinx.fem.Function(Vs)
    dofs = dolfinx.fem.locate_dofs_topological((W.sub(0), Vs), tdim - 1, rest)
    bcs.append(dolfinx.fem.dirichletbc(zero, dofs, W.sub(0)))
    problem = fp.LinearProblem(a, L, bcs=bcs)
    t1 = time.perf_counter()
    options = dict(DEFAULT_MIXED_OPTIONS if petsc_options is None else petsc_options)
    info = _solve(problem, options, petsc_options_prefix)
    wh = problem.u
    sig_h = wh.sub(0).collapse()
    uh = wh.sub(1).collapse()
    ids, xc, vals = cell_midpoint_values(mesh, uh)
    Q = uh.function_space
    nown = Q.dofmap.index_map.size_local * Q.dofmap.index_map_bs
    return FEMResult(
        u=uh,
        flux=sig_h,
        cell_ids=ids,
        cell_centres=xc,
        cell_values=vals,
        dof_coordinates=Q.tabulate_dof_coordinates()[: Q.dofmap.index_map.size_local, :gdim],
        dof_values=uh.x.array[:nown].copy(),
        timings={"forms": t1 - t0, "assemble": info["assemble"], "setup": info["setup"], "solve": info["solve"]},
        iterations=info["iterations"],
        converged_reason=info["converged_reason"],
        num_dofs=info["num_dofs"],
    )


def l2_error(uh: Any, exact: Any, degree_raise: int = 3) -> float:
    """``||uh - exact||_{L2}`` over the whole mesh (collective).

    ``exact`` is a UFL expression, or a NumPy callable of ``x`` ``(m, gdim)`` interpolated into a Lagrange
    space of degree ``deg(uh) + degree_raise``.
    """
    ufl = _ufl()
    import dolfinx.fem

    mesh = uh.function_space.mesh
    if not _is_ufl(exact):
        deg = uh.function_space.ufl_element().embedded_superdegree + degree_raise
        Q = dolfinx.fem.functionspace(mesh, ("Lagrange", deg))
        eh = dolfinx.fem.Function(Q)
        eh.interpolate(_np_interp(exact, mesh.geometry.dim))
        exact = eh
    err = dolfinx.fem.form(ufl.inner(uh - exact, uh - exact) * ufl.dx)
    return float(np.sqrt(mesh.comm.allreduce(dolfinx.fem.assemble_scalar(err), op=MPI.SUM)))
