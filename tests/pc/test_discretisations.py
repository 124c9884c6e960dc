"""The section 5.4 test problems as FEM (Q1/P1) and meshless (M-SPH) systems, and the PCs on them."""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.io.spe10 import MILLIDARCY
from meshless_plugin.pc import set_appctx
from meshless_plugin.problems.benchmarks import (
    BAR,
    DISCRETISATIONS,
    cell_centre_values,
    create_islands_problem,
    create_spe10_problem,
    matrix_asymmetry,
    node_data,
    problem_operator,
)

comm = MPI.COMM_WORLD
PY = {"pc_type": "python"}
DEFL = {**PY, "pc_python_type": "meshless_plugin.pc.DeflationPC", "deflation_space": "physics",
        "deflation_pc_type": "hypre"}
DEFL_SOR = {**PY, "pc_python_type": "meshless_plugin.pc.DeflationPC", "deflation_space": "physics",
            "deflation_pc_type": "sor"}
MSMBM = {**PY, "pc_python_type": "meshless_plugin.pc.MultiscalePC", "ms_pc_type": "bjacobi"}
KSP_OF = {"tpfa": "cg", "fem": "cg", "sph": "gmres"}


def solve(pr, options, ksp_type, prefix, rtol=1e-8, max_it=500, c=None):
    """``A x = b`` with the options under ``prefix``; CG/GMRES(200, right PC) on the true residual."""
    c = pr.A.getComm().tompi4py() if c is None else c
    opts = PETSc.Options()
    for k, v in options.items():
        opts[prefix + k] = v
    ksp = PETSc.KSP().create(comm=c)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(pr.A)
    ksp.setType(ksp_type)
    ksp.setTolerances(rtol=rtol, max_it=max_it)
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    if ksp_type == "gmres":
        ksp.setGMRESRestart(200)
        ksp.setPCSide(PETSc.PC.Side.RIGHT)
        opts[prefix + "ksp_gmres_cgs_refinement_type"] = "refine_always"
    set_appctx(ksp.getPC(), coordinates=pr.coordinates, labels=pr.labels, coefficient=pr.K)
    ksp.setFromOptions()
    x = pr.b.duplicate()
    ksp.solve(pr.b, x)
    its, reason = ksp.getIterationNumber(), int(ksp.getConvergedReason())
    for k in list(options) + ["ksp_gmres_cgs_refinement_type"]:
        opts.delValue(prefix + k)
    ksp.destroy()
    return x, its, reason


def drop(pr, x):
    """Pressure above the 50 bar of the outlet at all cell centres (gathered)."""
    return cell_centre_values(pr, x) - 50.0 * BAR


def rel_l2(u, ref):
    return float(np.linalg.norm(u - ref) / np.linalg.norm(ref))


@pytest.fixture(scope="module")
def islands():
    """48 x 48 islands at contrast 1e4 in the three discretisations."""
    out = {d: create_islands_problem(48, 1e4, comm, discretisation=d) for d in DISCRETISATIONS}
    yield out
    for pr in out.values():
        pr.destroy()


def test_sizes_and_data(islands):
    """FEM has (n+1)^2 unknowns (grid nodes), TPFA and SPH n^2 (cells); per-row data fit the rows."""
    sizes = {d: pr.A.getSize()[0] for d, pr in islands.items()}
    assert sizes == {"tpfa": 48 * 48, "fem": 49 * 49, "sph": 48 * 48}
    for d, pr in islands.items():
        nloc = pr.A.getLocalSize()[0]
        assert pr.b.getLocalSize() == nloc
        assert pr.coordinates.shape == (nloc, 2) and pr.K.shape == (nloc,) and pr.labels.shape == (nloc,)
        assert pr.extra.get("discretisation", "tpfa") == d
        assert comm.allreduce(set(pr.labels[pr.labels >= 0].tolist()), op=MPI.BOR) == set(range(64))
    assert islands["fem"].extra["symmetric"] and not islands["sph"].extra["symmetric"]
    assert matrix_asymmetry(islands["fem"].A) < 1e-14
    # FEM node data: a node touching an island cell carries the island's label and permeability
    fem = islands["fem"]
    assert np.all(fem.K[fem.labels >= 0] == 1e4 * MILLIDARCY)
    # 12 neighbours per particle with f = 1.001 (distance h, sqrt(2) h, 2 h), TPFA's 5-point stencil
    nnz = {d: int(pr.A.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"]) for d, pr in islands.items()}
    assert nnz["tpfa"] == 5 * 48 * 48 - 4 * 48
    assert 12.0 < nnz["sph"] / 48**2 < 13.0


def test_sph_with_one_neighbour_per_side_is_tpfa():
    """f = 0.5005: M-SPH (harmonic mean) with mirrored ghosts reproduces TPFA's rows and rhs: checks
    the volume scaling, the units of the Neumann inflow and the Dirichlet closure at once."""
    tp = create_islands_problem(32, 1e4, comm)
    sp = create_islands_problem(32, 1e4, comm, discretisation="sph", smoothing_factor=0.5005)
    out = []
    for pr in (tp, sp):
        x = pr.A.createVecRight()
        x.setArray(np.sin(pr.coordinates @ np.array([0.7, 1.3])) + 0.1 * pr.coordinates[:, 0])
        y = pr.A.createVecLeft()
        pr.A.mult(x, y)
        out.append((cell_centre_values(pr, y), cell_centre_values(pr, pr.b)))
        x.destroy()
        y.destroy()
    assert rel_l2(out[1][0], out[0][0]) < 1e-10
    assert rel_l2(out[1][1], out[0][1]) < 1e-10
    tp.destroy()
    sp.destroy()


def test_pressures_agree_with_tpfa(islands):
    """Relative L2 of the pressure drop (p - 50 bar at the cell centres) against TPFA.

    Measured at 48 x 48, contrast 1e4: FEM Q1 0.113 (0.060 at 96 x 96, 0.021 at 192 x 192: the
    staircase islands are sharper for the cell-centred scheme), SPH 6.5e-3; contrast 1 (linear
    pressure): ~1e-13 for both.
    """
    ref = None
    errs = {}
    for d, pr in islands.items():
        x, its, reason = solve(pr, {"pc_type": "hypre"}, KSP_OF[d], f"agree_{d}_", rtol=1e-11)
        assert reason > 0, (d, its, reason)
        u = drop(pr, x)
        x.destroy()
        ref = u if d == "tpfa" else ref
        errs[d] = rel_l2(u, ref)
    assert errs["fem"] < 0.2, errs
    assert errs["sph"] < 0.02, errs
    # homogeneous: the pressure is linear in x, which all three reproduce exactly
    for d in ("fem", "sph"):
        with create_islands_problem(24, 1.0, comm) as tp, \
                create_islands_problem(24, 1.0, comm, discretisation=d) as pr:
            x0, _, r0 = solve(tp, {"pc_type": "hypre"}, "cg", "lin_tpfa_", rtol=1e-12)
            x1, _, r1 = solve(pr, {"pc_type": "hypre"}, KSP_OF[d], f"lin_{d}_", rtol=1e-12)
            assert r0 > 0 and r1 > 0
            assert rel_l2(drop(pr, x1), drop(tp, x0)) < 1e-7
            x0.destroy()
            x1.destroy()


def test_spe10_layer_discretisations():
    """SPE10 layer 85: sizes, and FEM/SPH pressure drops within 0.3 / 0.15 of TPFA (measured 0.18 /
    0.087: the layer's channels are resolved by one or two cells)."""
    errs, ref = {}, None
    for d in DISCRETISATIONS:
        with create_spe10_problem(85, comm, discretisation=d) as pr:
            assert pr.A.getSize()[0] == (61 * 221 if d == "fem" else 60 * 220)
            x, its, reason = solve(pr, {"pc_type": "hypre"}, KSP_OF[d], f"spe_{d}_", rtol=1e-10)
            assert reason > 0, (d, its, reason)
            u = drop(pr, x)
            x.destroy()
            ref = u if d == "tpfa" else ref
            errs[d] = rel_l2(u, ref)
    assert errs["fem"] < 0.3 and errs["sph"] < 0.15, errs


# measured iterations at 48 x 48, contrast 1e4 (rtol 1e-8 on the true residual), serial:
# FEM (CG): deflation+hypre 7, MsMBM 46; SPH (GMRES): deflation+hypre 9, MsMBM 41
@pytest.mark.parametrize("disc, name, bound", [
    ("fem", "deflation", 15), ("fem", "msmbm", 80), ("sph", "deflation", 18), ("sph", "msmbm", 80),
])
def test_pcs_converge(islands, disc, name, bound):
    pr = islands[disc]
    x, its, reason = solve(pr, DEFL if name == "deflation" else MSMBM, KSP_OF[disc], f"conv_{disc}_{name}_")
    x.destroy()
    assert reason > 0 and its <= bound, (its, reason)


def test_fem_node_label_rule_matters():
    """With SOR inside, the physics deflation on FEM needs the island's boundary nodes in its vectors:
    measured 47 CG iterations with the closure rule, 88 with interior nodes only (89 without
    deflation), contrast 1e6."""
    its = {}
    for rule in ("closure", "interior"):
        with create_islands_problem(48, 1e6, comm, discretisation="fem", node_labels=rule) as pr:
            x, its[rule], reason = solve(pr, DEFL_SOR, "cg", f"rule_{rule}_")
            x.destroy()
            assert reason > 0
    assert its["closure"] < 0.75 * its["interior"], its


@pytest.mark.parametrize("disc", ["fem", "sph"])
def test_serial_and_parallel_agree(disc):
    """The same problem on this rank alone (COMM_SELF) and on all ranks: equal solutions and close
    iteration counts. MsMBM runs with a Jacobi smoother here, which does not depend on the partition
    (measured 141/141 FEM, 163/163 SPH on 1/2 ranks); deflation+hypre 8/9 FEM, 11/11 SPH. (With the
    block-Jacobi ILU smoother the counts follow the blocks: 58/69 FEM, 50/77 SPH, 76/93 TPFA.)"""
    msj = {**MSMBM, "ms_pc_type": "jacobi"}
    res = {}
    for tag, c in (("self", MPI.COMM_SELF), ("world", comm)):
        with create_islands_problem(48, 1e4, c, discretisation=disc) as pr:
            for name, opts in (("deflation", DEFL), ("msmbm", msj)):
                x, its, reason = solve(pr, opts, KSP_OF[disc], f"par_{tag}_{name}_", rtol=1e-10, c=c)
                assert reason > 0, (tag, name, its, reason)
                res[tag, name] = (its, drop(pr, x))
                x.destroy()
    for name, slack in (("deflation", 3), ("msmbm", 2)):
        (i1, u1), (i2, u2) = res["self", name], res["world", name]
        assert abs(i1 - i2) <= slack, (name, i1, i2)
        assert rel_l2(u2, u1) < 1e-6


def test_bad_discretisation_names_key_and_choices():
    with pytest.raises(ValueError, match=r"discretisation 'fvm'.*tpfa, fem, sph"):
        create_islands_problem(8, discretisation="fvm")
    with pytest.raises(ValueError, match=r"discretisation 'FEM'.*tpfa, fem, sph"):
        create_spe10_problem(85, comm, discretisation="FEM", kx=np.ones((60, 220, 1)))
    with pytest.raises(ValueError, match=r"fem_cell 'hex'.*quadrilateral, triangle"):
        create_islands_problem(8, discretisation="fem", fem_cell="hex")
    with pytest.raises(ValueError, match=r"unknown boundary side\(s\) \['left'\]"):
        problem_operator("sph", (4, 4), (1.0, 1.0), np.ones(16), ({"left": 1.0}, {}), comm)
    with pytest.raises(ValueError, match=r"K_cells must be finite and > 0; cell 3"):
        problem_operator("fem", (4, 4), (1.0, 1.0), np.r_[np.ones(3), -1.0, np.ones(12)], ({}, {}), comm)
    with pytest.raises(ValueError, match=r"node_labels rule 'all'.*closure, interior"):
        node_data((2, 2), np.arange(9), np.ones(4), -np.ones(4), "all")


def test_triangles_and_3d():
    """P1 on triangles (the same node count) and a small 3D box (hexahedra, SPH with 3D mirrors):
    homogeneous, all three give the linear pressure; heterogeneous, positive drops (measured relative
    L2 against TPFA on this 4 x 5 x 3 grid: FEM 0.47, SPH 0.25)."""
    with create_islands_problem(16, 1e4, comm, discretisation="fem", fem_cell="triangle") as pr:
        assert pr.A.getSize()[0] == 17 * 17 and pr.extra["fem_cell"] == "triangle"
    bc = ({"xmax": 5.0e6}, {"xmin": 1e-3})
    for hetero in (False, True):
        K = np.full(4 * 5 * 3, 1e-15)
        if hetero:
            K[::7] = 1e-12
        lab = np.where(K > 1e-14, 0, -1)
        ref = None
        for d in DISCRETISATIONS:
            with problem_operator(d, (4, 5, 3), (4.0, 5.0, 3.0), K, bc, comm, scale=1e-3 / 1e-15,
                                  labels=lab) as pr:
                assert pr.A.getSize()[0] == (5 * 6 * 4 if d == "fem" else 60)
                x, its, reason = solve(pr, {"pc_type": "hypre"}, KSP_OF[d], f"d3_{d}_", rtol=1e-12)
                assert reason > 0
                u = cell_centre_values(pr, x) - 5.0e6
                x.destroy()
                ref = u if d == "tpfa" else ref
                assert u.min() > 0
                assert rel_l2(u, ref) < (0.7 if hetero else 1e-7), (d, hetero, rel_l2(u, ref))
