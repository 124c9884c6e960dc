"""The PCs from the options database alone (issue 12, item 3): labels derived from the matrix, a strong
default inner PC, every option listed by ``-help`` with its default, ``-pc_view`` with the levels, the
coarse size, the operator complexity and the set-up time. Judged by the error against a direct solve."""

import re
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin._parallel import local_csr, mat_from_local_csr
from meshless_plugin.pc import (
    ADMMSPC,
    CPRPC,
    DeflationPC,
    MeshlessMGPC,
    MultiscalePC,
    build_deflation_space,
    python_pc_errors,
    set_appctx,
)
from meshless_plugin.pc.clusters import global_median, strong_clusters
from meshless_plugin.problems.benchmarks import (
    create_fractured_problem,
    create_islands_problem,
    direct_solution,
    solve_judged,
)

comm = MPI.COMM_WORLD
PC_DIR = Path(__file__).resolve().parents[2] / "meshless_plugin" / "pc"


def options_only(pr, name, data=None, prefix="oo_", max_it=300):
    """CG (true residual) with ``-pc_type python -pc_python_type meshless_plugin.pc.<name>`` and
    nothing else; ``data`` (e.g. coordinates) through set_appctx. Returns the judged run and the view."""
    opts = PETSc.Options()
    opts[prefix + "pc_type"] = "python"
    opts[prefix + "pc_python_type"] = f"meshless_plugin.pc.{name}"
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(pr.A)
    ksp.setType("cg")
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    if data:
        set_appctx(ksp.getPC(), **data)
    ksp.setFromOptions()
    x_ref = direct_solution(pr.A, pr.b)
    try:
        with python_pc_errors():
            j = solve_judged(ksp, pr.b, x_ref, rtol=1e-8, max_it=max_it)
        summary = ksp.getPC().getPythonContext().summary()
    finally:
        for k in ("pc_type", "pc_python_type"):
            opts.delValue(prefix + k)
        ksp.destroy()
        x_ref.destroy()
    return j, summary


def test_fractured_200_at_1e8_from_options_alone():
    """The issue's 'Defaults' line: a fractured 200 x 200 model at contrast 1e8, DeflationPC from the
    options alone (no labels, no coordinates) reaches an error of 1e-6 within 25 iterations and meets
    the residual test (measured: 5 and 9 iterations, serially)."""
    with create_fractured_problem(200, 1e8, comm) as pr:
        j, summary = options_only(pr, "DeflationPC", prefix="oo_f200_")
    assert 0 <= j.its_err <= 25 and 0 <= j.its_rtol <= 25, (j.its_err, j.its_rtol)
    assert j.error <= 1e-6
    assert "levels 2" in summary and "coarse size" in summary


@pytest.mark.parametrize("contrast", [1e6, 1e8])
@pytest.mark.parametrize("problem", ["islands", "fractures"])
def test_deflation_defaults_discs_and_fractures(problem, contrast):
    """DeflationPC from options alone on the discs (islands) and fractures, 64 x 64: the clusters of
    strong couplings of the matrix as space and BoomerAMG inside (measured 5-6 iterations to the error)."""
    make = create_islands_problem if problem == "islands" else create_fractured_problem
    with make(64, contrast, comm) as pr:
        j, _ = options_only(pr, "DeflationPC", prefix=f"oo_{problem[0]}{int(np.log10(contrast))}_")
    assert 0 <= j.its_err <= 15 and 0 <= j.its_rtol <= 20, (j.its_err, j.its_rtol)


def test_admms_needs_no_labels():
    """ADMMSPC with coordinates only (its space defaults to the clusters of the matrix) converges
    (the coarse space is MsMBM's, which does not adapt to the coefficient: 58 iterations serially to
    the error on the fractures at 1e6, 200 x 200)."""
    with create_fractured_problem(64, 1e6, comm) as pr:
        j, summary = options_only(pr, "ADMMSPC", data={"coordinates": pr.coordinates}, prefix="oo_adm_")
    assert 0 <= j.its_err <= 150 and 0 <= j.its_rtol <= 150, (j.its_err, j.its_rtol)


def _gathered(A):
    return sp.vstack(comm.allgather(local_csr(A))).tocsr()


@pytest.mark.parametrize("use_coefficient", [False, True])
def test_clusters_are_the_structures(use_coefficient):
    """On the islands every disc is one cluster (64 labels, each the set of one true island); on the
    fractures every cluster is a union of whole fractures; serial labels = parallel labels."""
    for make, n_true in ((create_islands_problem, 64), (create_fractured_problem, None)):
        with make(48, 1e6, comm) as pr:
            lab = strong_clusters(pr.A, pr.K if use_coefficient else None)
            lab_all = np.concatenate(comm.allgather(lab))
            true_all = np.concatenate(comm.allgather(pr.labels))
            # serial computation on the gathered matrix (and coefficient) on one rank
            A1 = mat_from_local_csr(_gathered(pr.A), pr.A.getSize()[0], MPI.COMM_SELF)
            K1 = np.concatenate(comm.allgather(pr.K))
            serial = strong_clusters(A1, K1 if use_coefficient else None)
            A1.destroy()
        assert np.array_equal(serial, lab_all)
        assert np.array_equal(lab_all >= 0, true_all >= 0)
        pairs = {(a, b) for a, b in zip(lab_all[lab_all >= 0], true_all[lab_all >= 0])}
        per_true = {}
        for a, b in pairs:
            per_true.setdefault(b, set()).add(a)
        assert all(len(v) == 1 for v in per_true.values())  # a structure is never split
        if n_true is not None:
            assert lab_all.max() + 1 == n_true and len(pairs) == n_true


def test_no_structure_gives_the_constant_and_refusals():
    with create_islands_problem(16, 1.0, comm) as pr:  # contrast 1: no strong coupling
        assert (strong_clusters(pr.A) < 0).all()
        Z = build_deflation_space("clusters", pr.A)
        assert Z.getSize()[1] == 1
        Z.destroy()
        with pytest.raises(ValueError, match="threshold must be > 1"):
            strong_clusters(pr.A, threshold=0.5)
        with pytest.raises(ValueError, match="owned rows"):
            strong_clusters(pr.A, np.ones(pr.A.getLocalSize()[0] + 1))
    assert global_median(np.array([1.0, 10.0, 100.0]) if comm.rank == 0 else np.array([]), comm) == \
        pytest.approx(10.0, rel=0.01)


CLASSES = {"deflation.py": [DeflationPC], "multiscale.py": [MultiscalePC, ADMMSPC], "cpr.py": [CPRPC],
           "multilevel.py": [MeshlessMGPC]}
GETTER = re.compile(r'o\.get(String|Int|Real|Bool)\("(\w+)"(?:,\s*([^,()]+?))?\)')


@pytest.mark.parametrize("module", sorted(CLASSES))
def test_every_option_is_registered_with_its_default(module):
    """Every option a PC reads is in its OPTIONS table (so -help lists it), with the literal default
    the code uses."""
    src = (PC_DIR / module).read_text()
    table = {}
    for cls in CLASSES[module]:
        table.update({name: default for name, default, _ in cls.OPTIONS})
    found = GETTER.findall(src)
    assert found
    for kind, name, literal in found:
        assert name in table, f"{module}: option {name!r} is read but not registered"
        if literal and re.fullmatch(r"[-+\d.e/ ]+|\"\w*\"|True|False", literal.strip()):
            assert eval(literal) == table[name], (module, name, literal, table[name])


def test_help_lists_the_options_with_defaults(capfd):
    opts = PETSc.Options()
    opts["help"] = None
    opts["hp_pc_type"] = "python"
    opts["hp_pc_python_type"] = "meshless_plugin.pc.DeflationPC"
    opts["hp_deflation_n_coarse"] = 32
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOptionsPrefix("hp_")
    try:
        ksp.setFromOptions()
    finally:
        for k in ("help", "hp_pc_type", "hp_pc_python_type", "hp_deflation_n_coarse"):
            opts.delValue(k)
        ksp.destroy()
    out = capfd.readouterr().out
    if comm.rank == 0:
        assert "-hp_deflation_space <now auto : formerly auto>" in out
        assert "-hp_deflation_n_coarse <now 32 : formerly 64>" in out
        assert "-hp_deflation_pc_type <now hypre : formerly hypre>" in out
        for name, _, _ in DeflationPC.OPTIONS:
            assert f"-hp_deflation_{name} <" in out


def test_pc_view_prints_levels_complexity_and_setup_time(capfd):
    with create_islands_problem(24, 1e6, comm) as pr:
        for name, data in (("DeflationPC", None), ("MultiscalePC", {"coordinates": pr.coordinates})):
            ksp = PETSc.KSP().create(comm=comm)
            ksp.setOperators(pr.A)
            ksp.setType("cg")
            pc = ksp.getPC()
            pc.setType("python")
            pc.setPythonType(f"meshless_plugin.pc.{name}")
            if data:
                set_appctx(pc, **data)
            ksp.setUp()
            ctx = pc.getPythonContext()
            ksp.view()
            out = capfd.readouterr().out
            lv = ctx.levels()
            assert len(lv) == 2 and lv[0][0] == pr.A.getSize()[0] and ctx.setup_time > 0
            if comm.rank == 0:
                assert f"levels 2 ({lv[0][0]} -> {lv[1][0]}), coarse size {lv[1][0]}, operator complexity" in out
                assert "set-up" in out
            ksp.destroy()
