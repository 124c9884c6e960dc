"""gmsh geometries that are not boxes, meshed with the gmsh Python API and read into dolfinx.

Shipped geometries (``meshless_plugin/data/geometry``): ``lshape.geo`` (L-shaped domain, re-entrant
corner) and ``reservoir_fault.geo`` (reservoir section with a low-permeability fault strip and a
high-permeability inclusion). Their physical groups are listed in the file headers.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from .._parallel import raise_collectively

__all__ = ["geometry_path", "load_gmsh_mesh", "tensor_from_cell_tags"]


def geometry_path(name: str) -> Path:
    """Path of a shipped geometry file, e.g. ``geometry_path("lshape.geo")``.

    Examples
    --------
    >>> geometry_path("lshape.geo").name
    'lshape.geo'
    """
    p = Path(str(resources.files("meshless_plugin") / "data" / "geometry" / name))
    if not p.is_file():
        have = sorted(q.name for q in p.parent.glob("*.geo"))
        raise FileNotFoundError(f"no shipped geometry {name!r} in {p.parent}; available: {', '.join(have)}")
    return p


def load_gmsh_mesh(
    path: str | Path,
    comm: Any,
    dim: int = 2,
    mesh_size: float | None = None,
    order: int = 1,
    ghosted: bool = True,
) -> tuple[Any, Any, Any]:
    """Mesh a ``.geo`` file (or read a ``.msh`` file) on rank 0 and distribute it as a dolfinx mesh.

    Parameters
    ----------
    path : path-like
        ``.geo`` (meshed here with ``gmsh.model.mesh.generate(dim)``) or ``.msh``.
    comm : MPI communicator
    dim : {2, 3}
        Topological (and geometric) dimension of the mesh.
    mesh_size : float, optional
        Sets the ``lc`` parameter of the shipped ``.geo`` files (``-setnumber lc``) before meshing.
    order : int
        Geometry order of the mesh.
    ghosted : bool
        Distribute with ``GhostMode.shared_facet`` (needed by cell-centred schemes in parallel).

    Returns
    -------
    mesh, cell_tags, facet_tags
        From :func:`dolfinx.io.gmshio.model_to_mesh`; tags are the physical group numbers.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist (on every rank).
    ValueError
        If gmsh cannot read or mesh the file (on every rank).
    """
    import dolfinx.io.gmshio
    import dolfinx.mesh
    import gmsh

    p = Path(path)
    raise_collectively(comm, None if p.is_file() else f"gmsh file {p} not found", FileNotFoundError)
    raise_collectively(comm, None if p.suffix in (".geo", ".msh") else f"{p}: expected a .geo or .msh file")
    started = False
    msg = None
    if comm.rank == 0:
        if not gmsh.isInitialized():
            gmsh.initialize()
            started = True
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.clear()
        try:
            if mesh_size is not None:
                gmsh.parser.setNumber("lc", [float(mesh_size)])
            gmsh.merge(str(p))  # merge, not open: open would clear the parser variable lc
            if p.suffix == ".geo":
                gmsh.model.mesh.generate(dim)
                gmsh.model.mesh.setOrder(order)
        except Exception as err:  # gmsh raises a bare Exception for a syntax or meshing error
            msg = f"gmsh file {p}: gmsh cannot read or mesh it: {err}"
            gmsh.clear()
            if started:
                gmsh.finalize()
    raise_collectively(comm, msg)  # on every rank, not only on rank 0 (the others would wait)
    try:
        mode = dolfinx.mesh.GhostMode.shared_facet if ghosted else dolfinx.mesh.GhostMode.none
        mesh, cell_tags, facet_tags = dolfinx.io.gmshio.model_to_mesh(
            gmsh.model, comm, 0, gdim=dim, partitioner=dolfinx.mesh.create_cell_partitioner(mode)
        )
    finally:
        if comm.rank == 0:
            gmsh.clear()
            if started:
                gmsh.finalize()
    return mesh, cell_tags, facet_tags


def tensor_from_cell_tags(mesh: Any, cell_tags: Any, values: dict[int, Any]) -> Any:
    """Cell-wise (DG0) ``(dim, dim)`` permeability Function from region tags.

    Parameters
    ----------
    mesh : dolfinx.mesh.Mesh
    cell_tags : dolfinx.mesh.MeshTags
        Region tags (e.g. the physical surfaces of ``reservoir_fault.geo``).
    values : dict
        ``{tag: K}`` with ``K`` a number, a ``(dim,)`` diagonal or a ``(dim, dim)`` tensor. Every tag
        present in ``cell_tags`` needs an entry (the error names the missing tag).
    """
    import dolfinx.fem
    import numpy as np
    from mpi4py import MPI

    from .tensors import as_cell_tensors

    gdim = mesh.geometry.dim
    tdim = mesh.topology.dim
    imap = mesh.topology.index_map(tdim)
    nk = imap.size_local + imap.num_ghosts
    tags = np.full(nk, -1, np.int64)
    tags[cell_tags.indices] = cell_tags.values
    present = sorted(set(mesh.comm.allreduce(set(np.unique(tags).tolist()), op=MPI.BOR)) - {-1})
    missing = [t for t in present if t not in values]
    untagged = mesh.comm.allreduce(int((tags[: imap.size_local] < 0).sum()))
    raise_collectively(
        mesh.comm,
        f"no permeability for cell tag(s) {missing}: pass values={{tag: K}} for all of {present}"
        if missing
        else (f"{untagged} cells carry no cell tag" if untagged else None),
    )
    K = np.zeros((nk, gdim, gdim))
    for t, val in values.items():
        K[tags == t] = as_cell_tensors(val, 1, gdim, comm=mesh.comm)[0]  # collective SPD check
    V = dolfinx.fem.functionspace(mesh, ("DG", 0, (gdim, gdim)))
    Kf = dolfinx.fem.Function(V, name="K")
    Kf.x.array.reshape(-1, gdim * gdim)[V.dofmap.list[:, 0]] = K.reshape(nk, -1)
    Kf.x.scatter_forward()
    return Kf
