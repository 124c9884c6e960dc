"""Point clouds from dolfinx meshes and function spaces, and meshless solutions back as Functions.

The particles of :func:`create_cloud_from_function_space` are the owned dofs of a scalar function
space, numbered as dolfinx numbers them (``index_map.local_range``), so a PETSc vector assembled on
the cloud has exactly the layout of ``Function.x.petsc_vec`` and :func:`to_function` is a copy plus a
ghost update. Vertices are the dofs of P1, cell midpoints the dofs of DG0.

Volumes are the lumped masses ``int phi_i dx`` (the dual-cell volumes for P1, the cell volumes for
DG0); boundary particles are the dofs on exterior facets, with the normalised lumped outward normal
``int phi_i n ds``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .pointcloud import PointCloud, assemble_cloud

__all__ = ["create_cloud_from_function_space", "create_cloud_from_mesh", "to_function"]


def create_cloud_from_function_space(V: Any, smoothing_factor: float = 1.2,
                                     kernel_support: float = 2.0) -> PointCloud:
    """A cloud whose particles are the owned dofs of the scalar space ``V``."""
    import dolfinx.fem as fem
    import ufl
    from dolfinx.fem.petsc import assemble_vector

    mesh = V.mesh
    comm = mesh.comm
    gdim = mesh.geometry.dim
    imap = V.dofmap.index_map
    bs = V.dofmap.index_map_bs
    if bs != 1:
        raise ValueError(f"create_cloud_from_function_space needs a scalar space, got block size {bs}")
    n = imap.size_local
    x = V.tabulate_dof_coordinates()[:n, :gdim]
    v = ufl.TestFunction(V)
    vol_vec = assemble_vector(fem.form(v * ufl.dx))
    vol_vec.ghostUpdate(addv=__import__("petsc4py").PETSc.InsertMode.ADD,
                        mode=__import__("petsc4py").PETSc.ScatterMode.REVERSE)
    vol = np.array(vol_vec.getArray(readonly=True)[:n])
    vol_vec.destroy()
    bad = np.flatnonzero(~(vol > 0))
    msg = None
    if bad.size:
        msg = (f"dof {int(imap.local_range[0] + bad[0])} of the {V.ufl_element()} space has a non-positive "
               "lumped volume: use P1 (vertices) or DG0 (cell midpoints)")
    from .._parallel import raise_collectively

    raise_collectively(comm, msg)
    # boundary dofs and lumped normals
    nrm = np.zeros((n, gdim))
    tags = np.zeros(n, np.int64)
    if V.ufl_element().basix_element.discontinuous is False:
        import dolfinx.mesh as dmesh

        tdim = mesh.topology.dim
        mesh.topology.create_connectivity(tdim - 1, tdim)
        facets = dmesh.exterior_facet_indices(mesh.topology)
        bdofs = fem.locate_dofs_topological(V, tdim - 1, facets)
        bdofs = bdofs[bdofs < n]
        Vv = fem.functionspace(mesh, ("Lagrange", 1, (gdim,))) if V.ufl_element().degree == 1 else None
        if Vv is not None:
            w = ufl.TestFunction(Vv)
            nv = assemble_vector(fem.form(ufl.inner(ufl.FacetNormal(mesh), w) * ufl.ds))
            from petsc4py import PETSc

            nv.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            arr = np.array(nv.getArray(readonly=True)).reshape(-1, gdim)[:n]
            nv.destroy()
            nrm[bdofs] = arr[bdofs]
            ln = np.linalg.norm(nrm, axis=1)
            nrm[ln > 0] /= ln[ln > 0, None]
        tags[bdofs] = 1
    spacing = vol ** (1.0 / gdim)
    return assemble_cloud(comm, x, vol, spacing, smoothing_factor, kernel_support, tags, nrm,
                          origin={"layout": "function-space", "space": V},
                          global_offset=int(imap.local_range[0]))


def create_cloud_from_mesh(mesh: Any, where: str = "vertices", smoothing_factor: float = 1.2,
                           kernel_support: float = 2.0) -> PointCloud:
    """Particles at the vertices (P1 dofs) or the cell midpoints (DG0 dofs) of a dolfinx mesh."""
    import dolfinx.fem as fem

    if where == "vertices":
        V = fem.functionspace(mesh, ("Lagrange", 1))
    elif where in ("cells", "midpoints"):
        V = fem.functionspace(mesh, ("DG", 0))
    else:
        raise ValueError(f"where must be 'vertices' or 'cells', got {where!r}")
    return create_cloud_from_function_space(V, smoothing_factor, kernel_support)


def to_function(cloud: PointCloud, values: Any, name: str = "u_meshless") -> Any:
    """The owned values of a meshless solution (array or PETSc Vec) as a dolfinx Function on the
    space the cloud came from."""
    import dolfinx.fem as fem

    V = cloud.origin.get("space")
    if V is None:
        raise ValueError("this cloud was not made from a dolfinx function space (create_cloud_from_mesh)")
    arr = values.getArray(readonly=True) if hasattr(values, "getArray") else np.asarray(values)
    u = fem.Function(V, name=name)
    u.x.array[: cloud.n_owned] = arr[: cloud.n_owned]
    u.x.scatter_forward()
    return u
