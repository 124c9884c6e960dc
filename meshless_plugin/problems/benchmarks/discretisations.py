r"""The pressure test problems of section 5.4 of [Thesis]_ as TPFA, FEM (P1/Q1) or meshless (M-SPH) systems.

:func:`problem_operator` builds the system of ``-div(K/mu grad p) = 0`` on a Cartesian box with the
boundary conditions of :func:`~meshless_plugin.problems.benchmarks.create_islands_problem` (Dirichlet
values in Pa, Neumann data as the *total* inflow through a side in m^3/s, no flow elsewhere; 2D
problems have a thickness of 1 m), scaled as the TPFA generators are (``A`` and ``b`` multiplied by
``scale = mu / K_ref``, so that the entries are O(1)). It reuses the project's assemblers:

``"tpfa"``
    :func:`~meshless_plugin.reference.tpfa.assemble_cartesian_tpfa` (cell-centred, harmonic
    transmissibilities): one unknown per cell, symmetric.
``"fem"``
    dolfinx Lagrange degree 1 on the box mesh of the grid: Q1 on quadrilaterals/hexahedra (default,
    ``fem_cell="quadrilateral"``: the mesh cells are the grid cells) or P1 on triangles/tetrahedra
    (``fem_cell="triangle"``, ``dolfinx.mesh.create_rectangle``'s right diagonal). ``K`` is a DG0
    function (the value of the grid cell containing each mesh cell's midpoint); the Neumann inflow
    is the boundary term ``<q, v>`` of Eq. (4.3)'s weak form; Dirichlet rows and columns are
    eliminated symmetrically (``assemble_matrix(a, bcs)`` with diagonal 1 and ``apply_lifting``), so
    the matrix is SPD. One unknown per grid node, ``prod(shape + 1)``; rows in dolfinx's
    (partition-dependent) dof order, MPIAIJ under ``mpirun``.
``"sph"``
    The meshless operator :func:`~meshless_plugin.operators.assemble_isotropic` (default
    ``"m-sph-harmonic"``, Eqs. (4.64)-(4.65), cubic spline) on particles at the cell centres with
    mirrored ghost cells beyond the faces (:func:`~meshless_plugin.cloud.create_cell_cloud` with
    ``boundary_layer="mirror"``), eliminated by :mod:`meshless_plugin.problems.mirror` (Dirichlet:
    antisymmetric about the value; Neumann: symmetric plus ``2 d q / K``): one unknown per cell, as in
    the unknown counts of section 5.4. The rows approximate ``-div(m grad p)`` per unit volume; they
    are multiplied by the cell volume so that ``A`` and ``b`` have TPFA's units. With
    ``smoothing_factor = 0.5005`` (one neighbour per side) the operator *is* TPFA's (to rounding,
    tested); the default ``1.001`` (Table 4.2's uniform layout) has 12 neighbours per particle on a
    square grid. The scheme is not symmetric by construction, so the problem says
    ``extra["symmetric"] = False`` (solve it with GMRES); ``extra["asymmetry"]`` records the
    measured ``||A - A^T||_F / ||A||_F`` (on a uniform lattice with mirrored ghosts it is at rounding
    level, see the notes).

Notes
-----
*Data at the FEM nodes.* The deflation and multiscale PCs need ``coordinates``, ``K`` and
``labels`` per unknown. A node gets the largest ``K`` of the grid cells around it and the label of
the structures it touches: the label of its adjacent labelled cells if they all agree, ``-1`` if it
touches none or two different ones (``node_labels="closure"``, default; with high contrast the
nodes of an island's cells, its boundary nodes included, move together, which is what a physics
deflation vector must span). ``node_labels="interior"`` labels only nodes whose adjacent cells all
carry the same label.

*Symmetry of the meshless operator.* On a uniform lattice every M-SPH row has the same geometry
(the mirrored ghosts complete the stencils next to the faces), so ``T_IJ = T_JI`` and the
eliminated system is symmetric to rounding (measured ``~1e-15`` on the islands problem). Perturbed
clouds, graded spacings or face particles make it non-symmetric; the benchmark treats it as
non-symmetric regardless.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from ..._parallel import mat_from_local_csr, raise_collectively
from ...reference.tpfa import assemble_cartesian_tpfa
from .problem import SIDES, Problem, cell_centres

__all__ = [
    "DISCRETISATIONS",
    "FEM_CELLS",
    "cell_centre_values",
    "check_discretisation",
    "matrix_asymmetry",
    "node_data",
    "problem_operator",
]

#: the discretisations :func:`problem_operator` builds
DISCRETISATIONS = ("tpfa", "fem", "sph")
#: ``fem_cell`` -> dolfinx cell type names in 2D and 3D
FEM_CELLS = {"quadrilateral": ("quadrilateral", "hexahedron"), "triangle": ("triangle", "tetrahedron")}
NODE_LABEL_RULES = ("closure", "interior")


def check_discretisation(name: Any, comm: Any = None, key: str = "discretisation") -> str:
    """Return ``name`` if it is one of :data:`DISCRETISATIONS`, else raise ``ValueError`` on all ranks.

    Examples
    --------
    >>> check_discretisation("fem")
    'fem'
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    ok = isinstance(name, str) and name in DISCRETISATIONS
    msg = f"unknown {key} {name!r}: choose one of {', '.join(DISCRETISATIONS)}"
    raise_collectively(comm, None if ok else msg)
    return name


def matrix_asymmetry(A: PETSc.Mat) -> float:
    """``||A - A^T||_F / ||A||_F`` (collective)."""
    At = A.transpose(PETSc.Mat())
    At.axpy(-1.0, A, PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    out = At.norm(PETSc.NormType.FROBENIUS) / max(A.norm(PETSc.NormType.FROBENIUS), 1e-300)
    At.destroy()
    return float(out)


def _check_inputs(shape, lengths, K, bc, comm) -> tuple[tuple[int, ...], npt.NDArray[np.float64], dict, dict]:
    shape = tuple(int(s) for s in shape)
    dim = len(shape)
    L = np.asarray(lengths, float)
    K = np.asarray(K, float).ravel()
    msg = None
    names = SIDES[: 2 * dim]
    try:
        dirichlet, neumann = (dict(d or {}) for d in bc)
    except (TypeError, ValueError):
        dirichlet, neumann = {}, {}
        msg = f"bc must be a pair (dirichlet, neumann) of dicts side -> value, got {bc!r}"
    if msg is None and (dim not in (2, 3) or L.shape != (dim,) or np.any(L <= 0) or min(shape) < 1):
        msg = f"shape {shape} and lengths {tuple(L)} must be 2 or 3 positive values each"
    elif msg is None and K.size != int(np.prod(shape)):
        msg = f"K_cells has {K.size} values; the grid {shape} has {int(np.prod(shape))} cells"
    elif msg is None and not np.all(np.isfinite(K) & (K > 0)):
        bad = int(np.flatnonzero(~(np.isfinite(K) & (K > 0)))[0])
        msg = f"K_cells must be finite and > 0; cell {bad} has {K[bad]!r}"
    elif msg is None:
        bad = [s for s in list(dirichlet) + list(neumann) if s not in names]
        if bad:
            msg = f"unknown boundary side(s) {bad}: choose from {', '.join(names)}"
    raise_collectively(comm, msg)
    return shape, K, dirichlet, neumann


def problem_operator(
    kind: str,
    shape: Sequence[int],
    lengths: Sequence[float],
    K_cells: npt.ArrayLike,
    bc: tuple[Mapping[str, float], Mapping[str, float]],
    comm: Any = None,
    *,
    scale: float = 1.0,
    viscosity: float = 1.0e-3,
    labels: npt.ArrayLike | None = None,
    K_data: npt.ArrayLike | None = None,
    name: str = "problem",
    extra: Mapping[str, Any] | None = None,
    fem_cell: str = "quadrilateral",
    node_labels: str = "closure",
    smoothing_factor: float = 1.001,
    scheme: str = "m-sph-harmonic",
    kernel: str = "cubic",
) -> Problem:
    r"""The system of ``-div(K/mu grad p) = 0`` on the box ``[0, lengths]`` with ``shape`` cells.

    Parameters
    ----------
    kind : ``"tpfa"``, ``"fem"`` or ``"sph"`` (:data:`DISCRETISATIONS`, see the module notes)
    shape, lengths : cells per direction (2 or 3 of them) and the box size (m)
    K_cells : (N,) permeability of the cells (m^2, x-slowest numbering), mobility included
    bc : ``(dirichlet, neumann)``: side name -> pressure (Pa), side name -> total inflow (m^3/s)
    scale : ``A`` and ``b`` are multiplied by it (``mu / K_ref`` in the generators)
    viscosity : Pa s
    labels : (N,) integer cell labels of the high-permeability structures (``-1`` elsewhere);
        default all ``-1``
    K_data : (N,) the permeability reported in ``Problem.K`` (default ``K_cells``; the generators
        pass ``K`` without the mobility)
    name, extra : copied into the :class:`~meshless_plugin.problems.benchmarks.Problem`
    fem_cell : ``"quadrilateral"`` (Q1 on quadrilaterals/hexahedra) or ``"triangle"`` (P1 on
        triangles/tetrahedra); FEM only
    node_labels : ``"closure"`` or ``"interior"``, the rule for labels at FEM nodes (module notes)
    smoothing_factor, scheme, kernel : of the meshless operator (SPH only)

    Returns
    -------
    Problem
        ``extra`` holds ``discretisation``, ``symmetric``, ``lengths`` and, per kind, ``cell_ids``
        (TPFA/SPH: the grid cell of every owned row) or ``node_ids`` (FEM: the flat index of the
        grid node of every owned row, ``(nx+1, ny+1[, nz+1])`` x-slowest).

    Raises
    ------
    ValueError
        Collectively: unknown ``kind`` (naming the allowed values), ``fem_cell`` or ``node_labels``,
        bad shapes, sides or permeabilities.
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    check_discretisation(kind, comm)
    shape, K, dirichlet, neumann = _check_inputs(shape, lengths, K_cells, bc, comm)
    lengths = tuple(float(v) for v in lengths)
    ncell = int(np.prod(shape))
    lab = np.full(ncell, -1, np.int64) if labels is None else np.asarray(labels, np.int64).ravel()
    Kd = K if K_data is None else np.asarray(K_data, float).ravel()
    raise_collectively(comm, None if lab.size == ncell and Kd.size == ncell else
                       f"labels ({lab.size}) and K_data ({Kd.size}) need one value per cell ({ncell})")
    info = {**dict(extra or {}), "lengths": lengths, "discretisation": kind}
    if kind == "tpfa":
        A, b = assemble_cartesian_tpfa(shape, lengths, K, comm, viscosity=viscosity, dirichlet=dirichlet,
                                       neumann=neumann, scale=scale)
        r0, r1 = A.getOwnershipRange()
        rows = np.arange(r0, r1)
        info.update(symmetric=True, cell_ids=rows)
        X = cell_centres(shape, lengths, rows)
        return Problem(A, b, X, Kd[rows], lab[rows], name, shape, ncell, info)
    if kind == "fem":
        return _fem_problem(shape, lengths, K, Kd, lab, dirichlet, neumann, comm, scale, viscosity,
                            name, info, fem_cell, node_labels)
    return _sph_problem(shape, lengths, K, Kd, lab, dirichlet, neumann, comm, scale, viscosity, name,
                        info, smoothing_factor, scheme, kernel)


def node_data(
    shape: Sequence[int], node_ids: npt.NDArray[np.int64], K_cells: npt.ArrayLike, labels: npt.ArrayLike,
    rule: str = "closure",
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """``(K, labels)`` at grid nodes ``node_ids`` from cell data (rules in the module notes).

    Examples
    --------
    >>> K, lab = node_data((2, 2), np.arange(9), [1.0, 1.0, 1.0, 9.0], [-1, -1, -1, 0])
    >>> K.reshape(3, 3).tolist()[1], lab.reshape(3, 3).tolist()
    ([1.0, 9.0, 9.0], [[-1, -1, -1], [-1, 0, 0], [-1, 0, 0]])
    >>> node_data((2, 2), np.arange(9), np.ones(4), [-1, -1, -1, 0], "interior")[1].tolist()
    [-1, -1, -1, -1, -1, -1, -1, -1, 0]
    """
    if rule not in NODE_LABEL_RULES:
        raise ValueError(f"unknown node_labels rule {rule!r}: choose one of {', '.join(NODE_LABEL_RULES)}")
    shape = tuple(int(s) for s in shape)
    dim = len(shape)
    K = np.asarray(K_cells, float).ravel()
    lab = np.asarray(labels, np.int64).ravel()
    ijk = np.array(np.unravel_index(np.asarray(node_ids, np.int64), tuple(s + 1 for s in shape)))
    n = ijk.shape[1]
    Kn = np.zeros(n)
    lo = np.full(n, np.iinfo(np.int64).max)  # smallest / largest label of the labelled adjacent cells
    hi = np.full(n, -1, np.int64)
    unlabelled = np.zeros(n, bool)  # some adjacent cell is unlabelled
    for corner in range(2**dim):  # the (at most 2^dim) cells around each node
        c = ijk - np.array([(corner >> a) & 1 for a in range(dim)])[:, None]
        ok = np.all((c >= 0) & (c < np.array(shape)[:, None]), axis=0)
        cell = np.ravel_multi_index(tuple(np.where(ok, c, 0)), shape)
        Kn = np.where(ok, np.maximum(Kn, K[cell]), Kn)
        lc = np.where(ok, lab[cell], -1)
        has = ok & (lc >= 0)
        lo = np.where(has, np.minimum(lo, lc), lo)
        hi = np.where(has, np.maximum(hi, lc), hi)
        unlabelled |= ok & (lc < 0)
    agree = (hi >= 0) & (lo == hi)
    if rule == "interior":
        agree &= ~unlabelled
    return Kn, np.where(agree, hi, -1).astype(np.int64)


def _fem_problem(shape, lengths, K, Kd, lab, dirichlet, neumann, comm, scale, viscosity, name, info,
                 fem_cell, node_labels) -> Problem:
    import dolfinx.fem
    import dolfinx.fem.petsc as fp
    import dolfinx.mesh
    import ufl

    from ...reference.fem import neumann_terms, side_facets

    msg = None
    if fem_cell not in FEM_CELLS:
        msg = f"unknown fem_cell {fem_cell!r}: choose one of {', '.join(FEM_CELLS)}"
    elif node_labels not in NODE_LABEL_RULES:
        msg = f"unknown node_labels rule {node_labels!r}: choose one of {', '.join(NODE_LABEL_RULES)}"
    raise_collectively(comm, msg)
    dim = len(shape)
    h = np.asarray(lengths) / np.asarray(shape)
    ct = getattr(dolfinx.mesh.CellType, FEM_CELLS[fem_cell][dim - 2])
    box = [np.zeros(dim), np.asarray(lengths, float)]
    create = dolfinx.mesh.create_rectangle if dim == 2 else dolfinx.mesh.create_box
    mesh = create(comm, box, list(shape), cell_type=ct)
    tdim = mesh.topology.dim
    cmap = mesh.topology.index_map(tdim)
    ncl = cmap.size_local + cmap.num_ghosts
    xc = dolfinx.mesh.compute_midpoints(mesh, tdim, np.arange(ncl, dtype=np.int32))[:, :dim]
    cell = np.ravel_multi_index(tuple(np.clip((xc / h).astype(np.int64), 0, np.asarray(shape) - 1).T), shape)
    Q = dolfinx.fem.functionspace(mesh, ("DG", 0))
    m = dolfinx.fem.Function(Q, name="mobility")
    m.x.array[Q.dofmap.list[:, 0]] = K[cell] * (scale / viscosity)  # scaled K / mu, Eq. (4.3)
    m.x.scatter_forward()
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", 1))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    a = dolfinx.fem.form(m * ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)
    # Neumann: n . (K/mu) grad p = Q / |side| (inflow > 0), scaled
    side_area = float(np.prod(lengths)) / np.asarray(lengths)
    qs = {s: float(q) * scale / side_area[SIDES.index(s) // 2] for s, q in neumann.items()}
    zero = dolfinx.fem.Constant(mesh, PETSc.ScalarType(0.0))
    Lform = zero * v * ufl.dx + neumann_terms(mesh, qs, None, 1, v)
    L = dolfinx.fem.form(Lform)
    bcs = []
    for side, g in dirichlet.items():
        facets, _ = side_facets(mesh, side, None, "dirichlet")
        dofs = dolfinx.fem.locate_dofs_topological(V, tdim - 1, facets)
        bcs.append(dolfinx.fem.dirichletbc(PETSc.ScalarType(g), dofs, V))
    Ad = fp.assemble_matrix(a, bcs=bcs, diagonal=1.0)  # rows and columns of Dirichlet dofs: SPD
    Ad.assemble()
    bg = fp.assemble_vector(L)
    fp.apply_lifting(bg, [a], bcs=[bcs])
    bg.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    fp.set_bc(bg, bcs)
    nown = V.dofmap.index_map.size_local
    # a plain AIJ copy of the owned rows: dolfinx's matrix keeps local-to-global maps that point
    # into the function space's index map, so it (and vectors made from it) must not outlive the space
    indptr, cols, vals = Ad.getValuesCSR()
    N = Ad.getSize()[0]
    A = mat_from_local_csr(sp.csr_matrix((vals, cols, indptr), shape=(nown, N)), N, comm, ncols_local=nown)
    Ad.destroy()
    b = A.createVecLeft()
    b.setArray(bg.getArray(readonly=True)[:nown])
    bg.destroy()
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    A.setOption(PETSc.Mat.Option.SYMMETRY_ETERNAL, True)
    A.setOption(PETSc.Mat.Option.SPD, True)
    X = V.tabulate_dof_coordinates()[:nown, :dim].copy()
    node = np.rint(X / h).astype(np.int64)
    node_ids = np.ravel_multi_index(tuple(node.T), tuple(s + 1 for s in shape)).astype(np.int64)
    Kn, labn = node_data(shape, node_ids, Kd, lab, node_labels)
    ndir = int(comm.allreduce(sum(int(bc.dof_indices()[1]) for bc in bcs)))  # owned Dirichlet dofs
    info.update(symmetric=True, node_ids=node_ids, fem_cell=fem_cell, node_labels=node_labels,
                n_dirichlet_dofs=ndir, n_cells=int(np.prod(shape)))
    return Problem(A, b, X, Kn, labn, name, tuple(shape), N, info)


def _sph_problem(shape, lengths, K, Kd, lab, dirichlet, neumann, comm, scale, viscosity, name, info,
                 smoothing_factor, scheme, kernel) -> Problem:
    from ...cloud import create_cell_cloud
    from ...kernels import get_kernel
    from ...operators import assemble_isotropic
    from ..mirror import mirror_closure, reduce_mirror_ghosts

    dim = len(shape)
    box = [[0.0, float(L)] for L in lengths]
    cloud = create_cell_cloud(box, shape, smoothing_factor=float(smoothing_factor),
                              kernel_support=get_kernel(kernel).support, comm=comm, boundary_layer="mirror")
    n = cloud.n_owned
    m = K[np.asarray(cloud.fields["cell"], np.int64)] * (scale / viscosity)  # ghosts: the mirrored cell's
    is_cell = np.asarray(cloud.fields["is_cell"][:n], bool)
    op = assemble_isotropic(cloud, m, scheme=scheme, kernel=kernel, dirichlet=~is_cell,
                            dirichlet_diagonal="auto")
    side_area = float(np.prod(lengths)) / np.asarray(lengths)
    q_side = np.zeros(2 * dim)  # scaled flux density n . (K/mu) grad p per side (inflow > 0)
    for s, q in neumann.items():
        q_side[SIDES.index(s)] = float(q) * scale / side_area[SIDES.index(s) // 2]
    lo, hi = np.zeros(dim), np.asarray(lengths, float)
    tol = 1e-9 * float(hi.max())

    def g(p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        out = np.zeros(len(p))
        for s, val in dirichlet.items():
            a, up = SIDES.index(s) // 2, SIDES.index(s) % 2
            out[np.abs(p[:, a] - (hi[a] if up else lo[a])) <= tol] = float(val)
        return out

    def q(p: npt.NDArray[np.float64], nrm: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        a = np.argmax(np.abs(nrm), axis=1)
        return q_side[2 * a + (nrm[np.arange(len(nrm)), a] > 0)]

    closure = mirror_closure(cloud, box, list(dirichlet), g if dirichlet else None, q,
                             np.repeat(m[:n, None], dim, axis=1))
    red = reduce_mirror_ghosts(op.A, cloud, closure)
    zero = op.A.createVecLeft()
    b = red.rhs(zero)
    A, red.A = red.A, None
    red.destroy()
    zero.destroy()
    vol = float(np.prod(np.asarray(lengths) / np.asarray(shape)))
    A.scale(vol)  # per-volume rows -> TPFA's units (integrated over the cell)
    b.scale(vol)
    ids = np.asarray(cloud.global_index[: red.n_owned], np.int64)
    info.update(symmetric=False, asymmetry=matrix_asymmetry(A), cell_ids=ids, scheme=scheme, kernel=kernel,
                smoothing_factor=float(smoothing_factor), n_gamma_star_fallback=op.n_fallback,
                n_ghost_particles=int(cloud.n_global - red.n_global))
    x = np.asarray(cloud.x[: red.n_owned], float).copy()
    op.destroy()
    return Problem(A, b, x, Kd[ids], lab[ids], name, tuple(shape), int(np.prod(shape)), info)


def cell_centre_values(problem: Problem, x: PETSc.Vec | npt.ArrayLike) -> npt.NDArray[np.float64]:
    """A solution at the centres of all grid cells, on every rank (collective; gathers).

    TPFA/SPH: the values of the cell unknowns. FEM: the mean of each cell's ``2^dim`` corner node
    values (the Q1 value at the centre; for P1 triangles a 4-node average).
    """
    comm = problem.A.getComm().tompi4py()
    vals = np.asarray(x.getArray(readonly=True) if isinstance(x, PETSc.Vec) else x, float)
    shape = tuple(problem.shape)
    if problem.extra.get("discretisation", "tpfa") == "fem":
        ids = problem.extra["node_ids"]
        nodes = np.zeros(int(np.prod([s + 1 for s in shape])))
        nodes[np.concatenate(comm.allgather(ids))] = np.concatenate(comm.allgather(vals))
        nodes = nodes.reshape([s + 1 for s in shape])
        dim = len(shape)
        out = np.zeros(shape)
        for corner in range(2**dim):
            off = [(corner >> a) & 1 for a in range(dim)]
            out += nodes[tuple(slice(o, o + s) for o, s in zip(off, shape))]
        return (out / 2**dim).ravel()
    ids = problem.extra.get("cell_ids")
    if ids is None:  # a TPFA generator's problem: rows are cells (fracture cells follow)
        r0, r1 = problem.A.getOwnershipRange()
        ids = np.arange(r0, r1)
    keep = ids < int(np.prod(shape))
    out = np.zeros(int(np.prod(shape)))
    out[np.concatenate(comm.allgather(ids[keep]))] = np.concatenate(comm.allgather(vals[keep]))
    return out
