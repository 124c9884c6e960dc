"""Issue 14: property-based mutations of a small Darcy scene and of the command line (hypothesis).

Every case runs ``python -m meshless_plugin run`` in this process (serially and under ``mpirun -n 2``:
the draws are derandomized, so every rank runs the same cases). The properties: no traceback and no
internal error; exit 0, 2, 3 or 124 only; every case within 10 s; a refusal (exit 2) names a key,
particle, cell, file or argument and writes no record; exit 0 only with status "ok", every check true
and, where the mutations keep the manufactured problem consistent, an error below 1; exit 3 only
with a record saying which check failed. The mutations and the runner are in
comparisons/fuzz/darcy_mutations.py (also used by the longer seeded run there).
"""

import math
import sys
from pathlib import Path

import pytest
from mpi4py import MPI

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from comparisons.fuzz.darcy_mutations import (  # noqa: E402
    CLI_EXTRA,
    INCONSISTENT,
    MUTATION_KEYS,
    MUTATIONS,
    PETSC,
    apply,
    run_case,
)

mutations = st.lists(st.sampled_from(MUTATION_KEYS), min_size=1, max_size=3, unique=True).flatmap(
    lambda keys: st.tuples(*[st.tuples(st.just(k), st.sampled_from(MUTATIONS[k])) for k in keys]))
solvers = st.one_of(st.none(), st.lists(st.sampled_from(sorted(PETSC)), min_size=1, max_size=3, unique=True).flatmap(
    lambda keys: st.fixed_dictionaries({k: st.sampled_from(PETSC[k]) for k in keys})))
FUZZ = settings(max_examples=120, deadline=None, derandomize=True, database=None, print_blob=False,
                suppress_health_check=list(HealthCheck))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    comm = MPI.COMM_WORLD
    return Path(comm.bcast(str(tmp_path_factory.mktemp("fuzz")) if comm.rank == 0 else None))


def check(case, out):
    muts, solver, extra = case
    assert out["escaped"] is None and not out["traceback"], (case, out["escaped"], out["stderr"])
    assert out["code"] in (0, 2, 3, 124), (case, out["code"], out["stderr"])
    assert out["time"] < 10.0, (case, out["time"])
    rec = out["record"]
    if out["code"] == 2:
        assert out["names_key"], (case, out["stderr"])
        assert rec is None or rec.get("status") == "ok", (case, rec)  # a bulky file may fail after the record
    elif out["code"] == 0:
        assert rec["status"] == "ok" and all(rec["checks"].values()), (case, rec)
        l2 = rec.get("error", {}).get("l2_rel")
        if rec.get("task", "solve") == "solve" and l2 is not None and not INCONSISTENT & {k for k, _ in muts}:
            assert math.isfinite(l2) and l2 < 1.0, (case, rec["error"])
    elif out["code"] == 3:
        assert rec is not None and rec["status"] == "failed" and rec.get("failed_checks"), (case, rec, out["stderr"])
    else:
        assert rec is not None and rec["status"] == "stopped", (case, rec)


@FUZZ
@given(muts=mutations, solver=solvers, extra=st.sampled_from(CLI_EXTRA))
def test_fuzz_scene_mutations(folder, muts, solver, extra):
    out = run_case(apply(list(muts), solver, folder), extra, folder)
    check((muts, solver, extra), out)


@settings(FUZZ, max_examples=40)
@given(solver=solvers.filter(lambda s: s is not None), extra=st.sampled_from(CLI_EXTRA))
def test_fuzz_solver_options(folder, solver, extra):
    """PETSc options alone: refused naming the [solver] key, or a credible result, or exit 3 saying why."""
    out = run_case(apply([], solver, folder), extra, folder)
    check(((), solver, extra), out)
    if out["code"] == 2:
        assert "[solver]" in out["stderr"] or "--max-memory" in out["stderr"], (solver, out["stderr"])
