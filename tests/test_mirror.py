"""Mirrored ghost cells of the cell layout (``[particles] boundary_layer = "mirror"``, section 4.5).

The reading (docs/reports/readings.md, "SPE10 boundary particles"): on the cell-centre lattice with
f = 0.5005, ghost cells mirrored across the faces and carrying the antisymmetric (Dirichlet) or
symmetric (Neumann) reflection make M-SPH with the harmonic mean (4.65) and Scheme III (4.69) the
TPFA scheme (4.4)-(4.5) up to a constant factor, so their solutions agree with TPFA's.
"""

import copy

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.cloud import create_cell_cloud
from meshless_plugin.problems import SceneError, parse_scene
from meshless_plugin.problems.compare import _gather_cells
from meshless_plugin.problems.mirror import mirror_closure
from meshless_plugin.problems.runner import run_scene

BOX2 = [[0.0, 1.0], [0.0, 2.0]]
BOX3 = [[0.0, 1.0], [0.0, 1.0], [0.0, 0.5]]


def _reflect(x, box):
    """Independent reference: reflect a point into the box across every face it lies beyond."""
    y = x.copy()
    for a, (lo, hi) in enumerate(box):
        if y[a] < lo:
            y[a] = 2 * lo - y[a]
        elif y[a] > hi:
            y[a] = 2 * hi - y[a]
    return y


@pytest.mark.parametrize("f,depth,corners", [(0.5005, 1, False), (1.001, 2, True)])
def test_mirror_layer_reaches_the_support_and_mirrors_the_right_cell(comm, f, depth, corners):
    nc = [5, 10]
    c = create_cell_cloud(BOX2, nc, smoothing_factor=f, comm=comm, boundary_layer="mirror")
    n = c.n_owned
    ghost = ~c.fields["is_cell"][:n]
    x = c.x[:n][ghost]
    sp = np.array([0.2, 0.2])
    # every ghost is within the support of some cell centre, and none lies deeper than `depth` layers
    lo = np.array([b[0] for b in BOX2]) + 0.5 * sp
    hi = np.array([b[1] for b in BOX2]) - 0.5 * sp
    excess = np.maximum(lo - x, 0) + np.maximum(x - hi, 0)
    radius = 2 * f * sp.max()
    n_two_faces = comm.allreduce(int(np.sum(np.sum(excess > 1e-9, axis=1) == 2)))  # collectives first
    n_cells = comm.allreduce(int(np.sum(c.fields["is_cell"][:n])))
    assert (n_two_faces > 0) == corners
    assert n_cells == 50
    assert np.all(np.linalg.norm(excess, axis=1) <= radius * (1 + 1e-9))
    assert np.all(np.round(excess / sp).max(axis=1, initial=0) <= depth)
    # the mirrored cell centre is the reflection, the mirrored cell's index is that of the reflected centre
    mx = np.array([_reflect(p, BOX2) for p in x]).reshape(-1, 2)
    assert np.allclose(c.fields["mirror_x"][:n][ghost], mx)
    ij = np.floor((mx - np.array([b[0] for b in BOX2])) / sp).astype(int)
    assert np.array_equal(c.fields["cell"][:n][ghost], ij[:, 0] * nc[1] + ij[:, 1])
    # ghosts have the full cell volume (the face particles of the default layout have half of it)
    assert np.allclose(c.volume[:n][ghost], sp.prod())


def test_mirror_closure_is_exact_for_linear_fields(comm):
    """u_G = s u_M + c reproduces a linear field, through edges and corners (three reflections in 3D)."""
    nc = [4, 5, 3]
    c = create_cell_cloud(BOX3, nc, smoothing_factor=1.001, comm=comm, boundary_layer="mirror")
    n = c.n_owned
    grad = np.array([0.7, -1.3, 2.1])
    kdiag = np.array([2.0, 0.5, 3.0])

    def u(p):
        return 1.0 + p @ grad

    def flux(p, nrm):  # n . K grad u for the diagonal K
        return nrm @ (kdiag * grad)

    Kn = np.broadcast_to(kdiag, (n, 3))
    M, s, const = mirror_closure(c, BOX3, ["ymin", "zmax", "xmin"], u, flux, Kn)
    ghost = ~c.fields["is_cell"][:n]
    three = np.sum([(c.fields["mirror_flip"][:n] >> a) & 1 for a in range(3)], axis=0) == 3
    assert comm.allreduce(int(np.sum(three & ghost))) > 0
    xm = c.fields["mirror_x"][:n]
    assert np.allclose(s * u(xm) + const, u(c.x[:n]), atol=1e-12)
    assert np.all(s[~ghost] == 1) and np.all(const[~ghost] == 0)
    # a Dirichlet reflection flips the sign: ghosts beyond ymin only have s = -1
    only_y = ghost & (c.fields["mirror_flip"][:n] == 2) & (c.x[:n, 1] < 0.0)
    assert np.all(s[only_y] == -1.0)


def _scene(dim, scheme, layer="mirror", f=0.5005, **method):
    if dim == 2:
        raw = {"name": "mirror2d", "domain": {"box": BOX2},
               "particles": {"layout": "cells", "n": [6, 12], "smoothing_factor": f},
               "physics": {"permeability": "exp(3 * sin(7 * x) * cos(5 * y))"},
               "boundary": {"dirichlet": ["ymin", "ymax"], "neumann": ["xmin", "xmax"],
                            "dirichlet_value": "where(y < 1.0, 1.0 + x, 0.5 * x)", "neumann_value": 0.0}}
    else:
        kh = "exp(2 * sin(5 * x + 3 * z) + y)"
        raw = {"name": "mirror3d", "domain": {"box": BOX3},
               "particles": {"layout": "cells", "n": [6, 6, 3], "smoothing_factor": f},
               "physics": {"permeability": [kh, kh, "1e-3 * exp(cos(4 * y) + x)"]},
               "boundary": {"dirichlet": ["ymin", "ymax"], "neumann": ["xmin", "xmax", "zmin", "zmax"],
                            "dirichlet_value": "where(y < 0.5, 1.0, 0.0)", "neumann_value": 0.0}}
    if layer is not None:
        raw["particles"]["boundary_layer"] = layer
    raw["method"] = {"scheme": scheme, **method}
    # a direct solve: these tests compare discretisations, and the face layout at f = 0.5005 is badly
    # conditioned (GMRES + BoomerAMG breaks down on it with 2 ranks)
    raw["solver"] = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
    return raw


def _cells(raw, comm):
    sc = parse_scene(copy.deepcopy(raw))
    if sc.method["scheme"] == "tpfa":
        sc.solver = {}
    res = run_scene(sc, comm)
    assert res.record["solver"]["converged"]
    n_cells = int(np.prod(sc.particles["n"]))
    return _gather_cells(comm, res.cell_ids, res.cell_values, n_cells), res.record


@pytest.mark.parametrize("dim,scheme,method", [(2, "m-sph-harmonic", {}), (2, "mmpfa", {}),
                                               (3, "mmpfa", {}), (3, "mmpfa", {"diagonal_part": "thesis"})])
def test_mirror_layer_makes_the_two_point_schemes_tpfa(comm, dim, scheme, method):
    ref, _ = _cells(_scene(dim, "tpfa"), comm)
    u, rec = _cells(_scene(dim, scheme, **method), comm)
    assert rec["n_dofs"] == len(ref)  # one unknown per cell, as TPFA
    assert np.max(np.abs(u - ref)) <= 1e-9 * np.max(np.abs(ref))
    # the default face layout does not: the face particle at h/2 dominates the rows next to the faces
    uf, _ = _cells(_scene(dim, scheme, layer=None, **method), comm)
    assert np.max(np.abs(uf - ref)) > 1e-3 * np.max(np.abs(ref))


def test_mirror_layer_solves_a_linear_field_exactly(comm):
    """Dirichlet and flux sides from an exact linear solution, constant anisotropic tensor."""
    raw = _scene(3, "mmpfa")
    raw["physics"]["permeability"] = [2.0, 3.0, 0.5]
    raw["exact"] = {"solution": "1 + x - 2 * y + 3 * z"}
    for k in ("dirichlet_value", "neumann_value"):
        del raw["boundary"][k]
    rec = run_scene(parse_scene(raw), comm).record
    assert rec["error"]["max_abs"] < 1e-9


def test_boundary_layer_is_validated():
    raw = _scene(2, "m-sph")
    for bad, where in ((lambda r: r["particles"].update(boundary_layer="ghosts"), "boundary_layer"),
                       (lambda r: r["particles"].update(layout="grid", n=[9, 9]), "layout = 'cells'"),
                       (lambda r: r.update(task="operator", exact={"solution": "x"}), "task = 'solve'")):
        r = copy.deepcopy(raw)
        bad(r)
        with pytest.raises(SceneError, match=where):
            parse_scene(r)
    with pytest.raises(ValueError, match="boundary_layer"):
        create_cell_cloud(BOX2, [3, 3], comm=MPI.COMM_WORLD, boundary_layer="ghost")


def test_compare_reports_the_fig_4_13_measures_for_a_mirror_scene(comm, tmp_path_factory):
    import json
    from pathlib import Path

    from meshless_plugin.problems.compare import run_comparison

    base = Path(comm.bcast(str(tmp_path_factory.mktemp("mirror")) if comm.rank == 0 else None))
    scene = base / "m.toml"
    if comm.rank == 0:
        scene.write_text(
            'name = "m"\n[domain]\nbox = [[0, 1], [0, 2]]\n[particles]\nlayout = "cells"\nn = [6, 12]\n'
            'smoothing_factor = 0.5005\nboundary_layer = "mirror"\n'
            '[physics]\npermeability = "spe10:box:1:6:1:12:85:85"\n'
            '[boundary]\ndirichlet = ["ymin", "ymax"]\nneumann = ["xmin", "xmax"]\n'
            'dirichlet_value = "where(y < 1, 1.0, 0.0)"\nneumann_value = 0.0\n'
            '[method]\nscheme = "m-sph-harmonic"\n')
    comm.Barrier()
    assert run_comparison([str(scene)], str(base / "out")) == 0
    comm.Barrier()
    recs = {r["label"]: r for r in json.loads((base / "out" / "results.json").read_text())}
    for m in ("m-sph-harmonic", "mmpfa"):
        e = recs[m]["error"]
        assert recs[m]["n_dofs"] == 72
        assert max(e["max_rel"], e["l2_rel"], e["max_diff_rel"]) < 1e-8
    assert recs["schwaiger"]["error"]["max_rel"] > 1e-3  # arithmetic mean: not TPFA
    assert "max diff / max ref" in (base / "out" / "report.md").read_text()
