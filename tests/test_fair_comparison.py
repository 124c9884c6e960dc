"""Issue 11's like-for-like comparison: equal timers (the steps add up to the total, the exact solution
and the error evaluation are outside it), true labels (FEM P1 on right-diagonal triangles is the 5-point
stencil, Q1 the 9-point 1:1 stencil), the verdict, and a quick comparison with records of one shape."""

import copy
import json
import time
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.problems import (
    build,
    load_scene,
    parse_scene,
    reference_runner,
    run_scene,
    runner,
)
from meshless_plugin.problems import errors as errors_mod

STEPS = ("cloud", "coefficient", "assemble", "rhs", "setup", "solve")
SOLVER = {"ksp_type": "gmres", "pc_type": "hypre", "ksp_rtol": 1e-10}


def _variant(name, n, scheme, solver=SOLVER):
    sc = load_scene(name)
    raw = copy.deepcopy(sc.raw)
    raw["particles"]["n"] = n
    raw["method"]["scheme"] = scheme
    raw["solver"] = dict(solver)
    return parse_scene(raw, sc.path)


@pytest.mark.parametrize("scheme", ["m-sph", "mmpfa", "tpfa", "mpfa-o", "fem-p1", "fem-q1"])
def test_steps_add_up_to_the_total_and_the_exact_solution_is_outside_it(scheme, monkeypatch):
    comm = MPI.COMM_WORLD
    sc = _variant("poisson_source_2d", [9, 9], scheme)
    run_scene(sc, comm)  # warm-up (JIT)
    delay = 1.0
    calls = {"exact": 0, "errors": 0}
    real_exact, real_errors = build.exact_solution_of, errors_mod.error_record

    def slow_exact(scene):
        calls["exact"] += 1
        time.sleep(delay)
        return real_exact(scene)

    def slow_errors(*a, **kw):
        calls["errors"] += 1
        time.sleep(delay)
        return real_errors(*a, **kw)

    for mod in (runner, reference_runner):
        monkeypatch.setattr(mod, "exact_solution_of", slow_exact)
        monkeypatch.setattr(mod, "error_record", slow_errors)
    rec = run_scene(sc, comm).record
    t = rec["times"]
    assert calls["exact"] >= 1 and calls["errors"] >= 1, calls  # the slowed functions were used
    assert sum(t[k] for k in STEPS) == pytest.approx(t["total"], rel=1e-12)  # the steps add up
    assert set(t) == set(STEPS) | {"total", "wall"}
    assert all(t[k] >= 0 for k in STEPS)
    # both slowed calls lie outside the timed steps: the wall clock holds them, the total does not (had
    # one been inside a step, wall - total would be about one delay; a 9 x 9 problem takes milliseconds)
    assert t["wall"] - t["total"] >= 2 * delay * 0.95, t


def _stencil_error(n, stencil):
    """The 5-point or 9-point (1:1) stencil solve of (4.82) on n x n nodes, its l2_rel at the interior
    nodes (equal control volumes), independent of the package's assemblers."""
    from meshless_plugin.problems.build import exact_solution_of

    sc = load_scene("dirichlet_4_82")
    ex = exact_solution_of(sc)
    s = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    u = ex.u(np.column_stack([X.ravel(), Y.ravel()])).reshape(n, n)
    inner = [(i, j) for i in range(1, n - 1) for j in range(1, n - 1)]
    idx = {p: k for k, p in enumerate(inner)}
    if stencil == 5:
        nb = {(1, 0): -1.0, (-1, 0): -1.0, (0, 1): -1.0, (0, -1): -1.0}
        diag = 4.0
    else:  # the Q1 stiffness on squares: 8/3 at the centre, -1/3 at all eight neighbours
        nb = {(a, b): -1.0 / 3.0 for a in (-1, 0, 1) for b in (-1, 0, 1) if (a, b) != (0, 0)}
        diag = 8.0 / 3.0
    A = np.zeros((len(inner), len(inner)))
    rhs = np.zeros(len(inner))
    for (i, j), k in idx.items():
        A[k, k] = diag
        for (a, b), w in nb.items():
            q = (i + a, j + b)
            if q in idx:
                A[k, idx[q]] = w
            else:
                rhs[k] -= w * u[q]
    uh = np.linalg.solve(A, rhs)
    ue = np.array([u[p] for p in inner])
    return float(np.linalg.norm(uh - ue) / np.linalg.norm(ue))


def test_fem_p1_on_right_triangles_is_the_5_point_stencil_and_q1_the_9_point():
    """Issue 11: on (4.82) at N = 6 nodes a side, fem-p1 (right-diagonal triangles) has the 5-point
    stencil's error -- the same linear system -- and fem-q1 (quadrilaterals) the 9-point 1:1 stencil's."""
    lu = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
    e = {s: run_scene(_variant("dirichlet_4_82", [6, 6], s, lu), MPI.COMM_WORLD).record["error"]["l2_rel"]
         for s in ("fem-p1", "fem-q1")}
    e5, e9 = _stencil_error(6, 5), _stencil_error(6, 9)
    assert e["fem-p1"] == pytest.approx(e5, rel=1e-9)
    assert e["fem-q1"] == pytest.approx(e9, rel=1e-9)
    assert abs(e5 - e9) > 0.1 * e5  # the two labels are different methods (measured 2.66e-3, 3.25e-3)


def test_verdict_picks_the_cheapest_and_leaves_the_reference_out():
    from meshless_plugin.problems.compare import verdict

    def rec(label, e, t, ref=False):
        return {"scene": "s", "label": label, "n_dofs": int(1 / e), "error": {"l2_rel": e},
                "times": {"total": t}, "reference_run": ref}

    recs = [rec("tpfa", 1e-3, 1.0), rec("tpfa", 1e-5, 4.0), rec("m-sph", 1e-3, 0.5), rec("m-sph", 1e-4, 8.0),
            rec("mpfa-o", 1e-9, 0.1, ref=True)]
    v = verdict(recs)["s"]
    assert v["1e-03"]["method"] == "m-sph" and v["1e-03"]["ratio"] == 1.0
    assert v["1e-04"]["method"] == "tpfa" and v["1e-04"]["meshless"] == "m-sph"
    assert v["1e-04"]["ratio"] == pytest.approx(8.0 / v["1e-04"]["time"])
    assert v["1e-02"]["method"] == "m-sph"  # reached by its cheapest run
    assert all(c["method"] != "mpfa-o" for c in v.values())  # the reference run is not ranked


def test_quick_comparison_has_a_verdict_and_records_of_one_shape(tmp_path_factory):
    from meshless_plugin.problems.compare import run_comparison

    comm = MPI.COMM_WORLD
    base = Path(comm.bcast(str(tmp_path_factory.mktemp("cmp")) if comm.rank == 0 else None))
    assert run_comparison(["poisson_source_2d"], str(base), quick=True, repeats=2) == 0
    comm.Barrier()
    report = (base / "report.md").read_text()
    recs = json.loads((base / "results.json").read_text())
    assert report.startswith("# Side-by-side comparison") and "## Verdict" in report
    assert "| nan" not in report.lower() and "nan |" not in report.lower()  # a dash where nothing applies
    assert len({tuple(sorted(r["error"])) for r in recs}) == 1  # every record has the same error keys
    labels = {r["label"] for r in recs}
    assert {"fem-p1", "fem-q1", "fem-p2", "tpfa", "mpfa-o", "m-sph", "mmpfa"} <= labels
    for r in recs:
        assert r["repeats"] == 2 and r["times"]["total"] <= r["times"]["total_median"]
        assert sum(r["times"][k] for k in STEPS) == pytest.approx(r["times"]["total"], rel=1e-12)
    for png in ("poisson_source_2d_error_vs_time.png", "poisson_source_2d_field.png"):
        assert (base / png).read_bytes()[:4] == b"\x89PNG"
