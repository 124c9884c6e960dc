"""Every bad input stops with a clear, collective error that names the key or particle (the command
line's answers to bad input are in tests/test_cli.py)."""

import json

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.cloud import create_box_cloud, create_cloud_from_points, find_neighbours
from meshless_plugin.kernels import compute_sph_terms
from meshless_plugin.operators import assemble_isotropic
from meshless_plugin.problems import SceneError, parse_scene

BASE = {
    "name": "t",
    "domain": {"box": [[0.0, 1.0], [0.0, 1.0]]},
    "particles": {"n": [7, 7]},
    "exact": {"solution": "1 + x + y"},
}


def scene(**changes):
    d = json.loads(json.dumps(BASE))
    for key, value in changes.items():
        sec, _, k = key.partition("__")
        if k:
            d.setdefault(sec, {})[k] = value
        else:
            d[sec] = value
    return d


@pytest.mark.parametrize("changes,match", [
    ({"method__scheme": "sph"}, r"\[method\] scheme = 'sph' is not valid"),
    ({"method__kernel": "gauss"}, r"\[method\] kernel"),
    ({"method__schemes": "m-sph"}, r"unknown key \[method\] schemes"),
    ({"particle": {"n": [3, 3]}}, r"unknown key 'particle'"),
    ({"particles__n": [5]}, r"\[particles\] n has 1 entries"),
    ({"particles__perturbation": 0.7}, r"\[particles\] perturbation"),
    ({"boundary__dirichlet": ["zmax"]}, r"side\(s\) zmax"),
    ({"boundary__dirichlet": ["left"]}, r"\[boundary\] dirichlet"),
    ({"task": "simulate"}, r"task = 'simulate'"),
    ({"exact__solution": "x + foo(y)"}, None),
])
def test_bad_scene_keys_are_named(changes, match):
    d = scene(**changes)
    if match is None:
        # parses, but the unknown function is reported when the expression is used
        from meshless_plugin.problems.runner import run_scene

        with pytest.raises(ValueError, match="unknown name"):
            run_scene(parse_scene(d))
        return
    with pytest.raises(SceneError, match=match):
        parse_scene(d)


def test_missing_fields_are_named():
    d = scene()
    del d["particles"]
    with pytest.raises(SceneError, match=r"missing key \[particles\] n"):
        parse_scene(d)
    d = scene()
    del d["exact"]
    with pytest.raises(SceneError, match="dirichlet_value is missing"):
        parse_scene(d)


@pytest.mark.parametrize("perm,what", [("-1.0", "non-positive"), ("where(x > 0.5, 1.0, -2.0)", "non-positive"),
                                       ("sqrt(x - 2)", "NaN")])
def test_bad_permeability_names_the_particle(perm, what):
    from meshless_plugin.problems.runner import run_scene

    with pytest.raises(ValueError, match=rf"permeability is {what}.*particle \d+ at \["):
        with np.errstate(invalid="ignore"):
            run_scene(parse_scene(scene(physics__permeability=perm)))


def test_too_few_neighbours_names_the_particle(comm):
    c = create_box_cloud([[0, 1], [0, 1]], [11, 11], smoothing_factor=0.4, comm=comm)
    with pytest.raises(ValueError, match=r"particle \d+ at \[.*has 0 neighbour\(s\).*increase smoothing_factor"):
        assemble_isotropic(c, 1.0, "m-sph")


def test_duplicate_points_are_named():
    x = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.0], [0.0, 0.5], [0.5, 0.5]])
    comm = MPI.COMM_SELF
    c = create_cloud_from_points(x, volume=0.25, spacing=0.5, smoothing_factor=1.2, comm=comm)
    with pytest.raises(ValueError, match=r"duplicate points: particles 1 and 2 coincide at \[0.5, 0.0\]"):
        find_neighbours(c, 2.0)


def test_singular_correction_matrix_is_named():
    x = np.stack([np.linspace(0, 1, 6), np.zeros(6)], axis=1)  # collinear points in 2D
    c = create_cloud_from_points(x, volume=0.04, spacing=0.2, smoothing_factor=1.2, comm=MPI.COMM_SELF)
    nb = find_neighbours(c, 2.0)
    with pytest.raises(ValueError, match=r"singular correction matrix C \(Eq. \(2.37\)\) at particle 0"):
        compute_sph_terms(c, nb)
    with pytest.raises(ValueError, match=r"particle 0 at \[0.0, 0.0\] \(scheme row\) has a singular correction"):
        assemble_isotropic(c, 1.0, "schwaiger")


def test_nan_coordinates_are_named():
    x = np.array([[0.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(ValueError, match=r"point 1 has a non-finite coordinate"):
        create_cloud_from_points(x, volume=1.0, comm=MPI.COMM_SELF)


def test_unknown_petsc_option_is_named():
    from meshless_plugin.problems.runner import run_scene

    d = scene(solver={"ksp_type": "gmres", "pc_type": "jacobi", "ksp_rtoll": 1e-8})
    with pytest.raises(SceneError, match=r"unknown or unused PETSc option\(s\): ksp_rtoll"):
        run_scene(parse_scene(d))


def test_zero_corner_rows_are_named(comm):
    """f = 0.5005: a lattice corner has two neighbours; Schwaiger/M-SPH rows vanish there."""
    c = create_box_cloud([[0, 1], [0, 1]], [6, 6], smoothing_factor=0.5005, comm=comm)
    with pytest.raises(ValueError, match=r"particle 0 at \[0.0, 0.0\] \(scheme row\) has an identically zero"):
        assemble_isotropic(c, 1.0, "schwaiger")
    op = assemble_isotropic(c, 1.0, "schwaiger", allow_zero_rows=True)  # e.g. for task = "operator"
    op.destroy()
    d = c.boundary_mask()[: c.n_owned]
    op = assemble_isotropic(c, 1.0, "m-sph", dirichlet=d)  # corners as Dirichlet rows: fine
    op.destroy()


# ---------------------------------------------------------------------------------------------------
# Issue 14: every example of the issue, through the command line (exit 2 and a message naming the key,
# or a correct answer), serially and on 2 ranks.

def _shared_dir(tmp_path_factory):
    from pathlib import Path

    comm = MPI.COMM_WORLD
    return Path(comm.bcast(str(tmp_path_factory.mktemp("bad")) if comm.rank == 0 else None))


def _run_cli(table, folder, capsys, *extra):
    """Exit code and rank 0's stderr of ``run`` on a scene table written to ``folder``."""
    from meshless_plugin.cli.main import main
    from meshless_plugin.io import write_scene_toml

    comm = MPI.COMM_WORLD
    path = folder / "scene.toml"
    if comm.rank == 0:
        write_scene_toml(path, table)
    comm.Barrier()
    code = main(["run", str(path), "--quiet", *extra])
    err = capsys.readouterr().err
    return code, comm.bcast(err if comm.rank == 0 else None)


ISSUE_14_REFUSED = [
    ({"exact__solution": "x/0"}, r"\[exact\] solution = 'x/0': .*undefined"),
    ({"physics__permeability": float("nan")}, r"\[physics\] permeability: a number must be finite"),
    ({"physics__permeability": "x > 0.5"}, r"\[physics\] permeability = 'x > 0.5': a comparison is not a value"),
    ({"exact__solution": "Heaviside(x-0.5)"}, r"\[exact\] solution = 'Heaviside\(x-0.5\)': .*Dirac delta"),
    ({"output__vtu": "out.txt"}, r"\[output\] vtu = 'out.txt' is not valid: expected a file path ending in .vtu"),
    ({"particles__smoothing_factor": 0.001}, r"\[particles\] smoothing_factor = 0.001 is not valid: .*\(0.5, 2.0\]"),
    ({"particles__smoothing_factor": 4.0}, r"\[particles\] smoothing_factor = 4.0 is not valid"),  # fuzz seed 14
    ({"particles__n": [2, 2]}, r"\[particles\] n = \[2, 2\]: layout 'grid' needs at least 3"),  # fuzz seed 14
    ({"exact__solution": "0"}, r"\[exact\] solution = '0': the exact solution is zero everywhere"),  # seed 15
    ({"exact__solution": "x - x"}, r"\[exact\] solution = 'x - x': the exact solution is zero"),
    ({"particles__smoothing_factor": 1000.0}, r"\[particles\] smoothing_factor = 1000.0 is not valid"),
    ({"particles__smoothing_factor": 1e300}, r"\[particles\] smoothing_factor"),
    ({"particles__n": [2**40, 2**40]}, r"\[particles\] n = .*needs about .* GiB.*--max-memory"),
    ({"particles__n": [2**20, 2**20]}, r"\[particles\] n = .*needs about .* GiB"),
    ({"particles__rotation": 30.0}, r"\[particles\] rotation = 30.0 needs task = 'operator'"),
    ({"particles__n": [3, 1000]}, r"\[particles\] n = \[3, 1000\].*differ by more than a factor 4"),
    ({"physics__permeability": "9**9**9"}, r"\[physics\] permeability = '9\*\*9\*\*9': .*no exponent towers"),
    ({"exact__solution": "x**1000"}, r"\[exact\] solution = 'x\*\*1000': an exponent must be"),
    ({"physics__source": "1e999"}, r"\[physics\] source"),
    ({"solver": {"ksp_type": "nonesuch"}}, r"\[solver\] ksp_type = 'nonesuch': PETSc does not take it: Unknown type"),
    ({"solver": {"ksp_type": "gmres", "ksp_rtol": "abc"}}, r"\[solver\] ksp_rtol = 'abc': PETSc does not take it"),
    ({"solver": {"ksp_type": "gmres", "pc_type": "nope"}}, r"\[solver\] pc_type = 'nope'"),
    ({"solver": {"ksp_type": "gmres", "ksp_rtoll": 1e-8}},
     r"\[solver\] unknown or unused PETSc option\(s\): ksp_rtoll"),
    ({"solver": {"ksp_type": "cg", "pc_type": "icc"}}, r"\[solver\] ksp_type = 'cg', pc_type = 'icc': .*symmetric"),
    ({"domain__box": [[0.0, 1e-300], [0.0, 1.0]]}, r"\[domain\] box = .*extent"),
]


@pytest.mark.parametrize("changes,match", ISSUE_14_REFUSED, ids=[str(c) for c, _ in ISSUE_14_REFUSED])
def test_issue_14_examples_are_refused_naming_the_key(changes, match, tmp_path_factory, capsys):
    import re

    folder = _shared_dir(tmp_path_factory)
    code, err = _run_cli(scene(**changes), folder, capsys)
    assert code == 2, err
    assert re.search(match, err), err
    assert "Traceback" not in err
    assert sorted(p.name for p in folder.iterdir()) == ["scene.toml"]  # nothing written


def test_issue_14_output_paths_are_refused_before_the_run(tmp_path_factory, capsys):
    folder = _shared_dir(tmp_path_factory)
    if MPI.COMM_WORLD.rank == 0:
        (folder / "afile").write_text("a file, not a folder")
    MPI.COMM_WORLD.Barrier()
    cases = [({"output__png": str(folder / "afile" / "u.png")}, r"\[output\] png = .*afile' is a file, not a folder"),
             ({"output__vtu": str(folder / ("a" * 300 + ".vtu"))}, r"\[output\] vtu = .*file name is longer than"),
             ({"output__vtu": str(folder)}, r"\[output\] vtu = .* is not valid")]
    import re

    for changes, match in cases:
        code, err = _run_cli(scene(**changes), folder, capsys)
        assert code == 2 and re.search(match, err), err
    code, err = _run_cli(scene(), folder, capsys, "--json", str(folder / "afile" / "r.json"))
    assert code == 2 and re.search(r"--json = .*is a file, not a folder", err), err


def test_issue_14_gmsh_syntax_error_is_refused_on_every_rank(tmp_path_factory, capsys):
    folder = _shared_dir(tmp_path_factory)
    if MPI.COMM_WORLD.rank == 0:
        (folder / "bad.geo").write_text("Point(1) = {0, 0, 0\n")
    MPI.COMM_WORLD.Barrier()
    table = {"name": "g", "domain": {"gmsh": "bad.geo"}, "exact": {"solution": "x"}}
    code, err = _run_cli(table, folder, capsys)
    assert code == 2 and "bad.geo: gmsh cannot read or mesh it" in err and "syntax error" in err, err


def test_issue_14_memory_estimate_and_override(tmp_path_factory, capsys):
    from meshless_plugin.problems.scene import estimate_memory

    small = parse_scene(scene())
    big = parse_scene(scene(particles__n=[400, 400]))
    e0, e1 = estimate_memory(small), estimate_memory(big)
    assert e0["particles"] == 49 and e1["particles"] == 160000
    assert 10 < e1["neighbours"] < 30  # pi (2 f)^2 = 18.1 at f = 1.2 in 2D
    assert e1["bytes"] > e0["bytes"]
    folder = _shared_dir(tmp_path_factory)
    code, err = _run_cli(scene(particles__n=[400, 400]), folder, capsys, "--max-memory", "100M")
    assert code == 2 and "allowed (--max-memory)" in err, err
    code, err = _run_cli(scene(), folder, capsys, "--max-memory", "none")
    assert code == 0, err


def test_issue_14_messages_do_not_depend_on_the_rank_count(comm):
    """raise_collectively: no '[rank r]' prefix, particle counts summed over the ranks."""
    from meshless_plugin._parallel import raise_collectively

    c = create_box_cloud([[0, 1], [0, 1]], [11, 11], smoothing_factor=0.4, comm=comm)
    with pytest.raises(ValueError) as info:
        assemble_isotropic(c, 1.0, "m-sph")
    text = str(info.value)
    assert not text.startswith("[rank") and "121 particle(s) are affected" in text, text
    msg = f"particle 3 is bad; {comm.rank + 1} particle(s) affected" if comm.rank % 2 == 0 else None
    total = sum(r + 1 for r in range(comm.size) if r % 2 == 0)
    with pytest.raises(ValueError, match=rf"^particle 3 is bad; {total} particle\(s\) affected$"):
        raise_collectively(comm, msg)


def test_issue_14_operator_task_with_a_zero_source_reports_no_relative_error():
    """A harmonic exact solution: the source is 0, a relative error is undefined (was 2.4e302)."""
    from meshless_plugin.problems.runner import run_scene

    rec = run_scene(parse_scene(scene(task="operator", exact__solution="x*y + x - y"))).record
    assert rec["error"]["l2_rel"] is None and np.isfinite(rec["error"]["l2"]) and rec["error"]["l2"] < 1.0


@pytest.mark.parametrize("expr,match", [
    ("x" + "+x" * 500, "more than 400 terms"), ("x" * 2001, "longer than 2000"), ("x**y**2", "exponent towers"),
    ("x < y < 1", "comparison"), ("x if y else 1", "IfExp"), ("x.real", "Attribute"), ("(lambda: 1)()", "Lambda"),
    ("x ^ 2", "BitXor"), ("log(0*x)", "undefined"), ("1/(x-x)", "undefined"), ("__import__('os')", "unknown name"),
])
def test_issue_14_expressions_outside_the_budget_are_refused(expr, match):
    from meshless_plugin.problems.exact import expression_solution

    with pytest.raises(ValueError, match=r"\[exact\] solution.*" + match):
        expression_solution(expr, 2)


def test_issue_14_expression_budget_accepts_the_shipped_forms():
    from meshless_plugin.problems.exact import expression_function, expression_solution

    for expr in ("1 + x + y", "np.sin(pi*x)*np.sinh(pi*y)", "x**3 + y**3", "where(x > 0.5, 1.0, 2.0)", "x**-2.5",
                 "exp(-(x-0.5)**2/0.01)", "x**(1+y)"):
        expression_function(expr, "[physics] permeability", 2)
    sol = expression_solution("x**2 * y", 2, mobility=["1 + x", "2"])
    # -div(K grad u) = -(d_x((1 + x) 2 x y) + d_y(2 x^2)) = -(2 x y + 2 (1 + x) y) = -2 at (0.5, 0.5)
    assert np.allclose(sol.source(np.array([[0.5, 0.5]])), -(2 * 0.5 * 0.5 + 2 * 1.5 * 0.5))


def test_fuzz_finding_sides_without_a_condition_are_refused():
    """Found by tests/test_fuzz_darcy.py: dirichlet = ['xmin'] alone left three sides with meshless rows
    and no condition; the answer was l2_rel = 1.17 with exit 0."""
    with pytest.raises(SceneError, match=r"\[boundary\] side\(s\) xmax, ymin, ymax have no condition"):
        parse_scene(scene(boundary={"dirichlet": ["xmin"], "neumann": []}))
    parse_scene(scene(boundary={"dirichlet": ["xmin"], "neumann": ["xmax", "ymin", "ymax"]}))


@pytest.mark.parametrize("perm", [[1.0], [1.0, 2.0, 3.0], [[1.0, 0.0], [0.0]], [[1.0, 0.0]], [1.0, [2.0]]])
def test_fuzz_finding_permeability_tensors_of_the_wrong_size_are_refused(perm):
    """Found by comparisons/fuzz/run_darcy_fuzz.py (seed 14): permeability = [1.0] in 2D ended in an
    IndexError inside the symbolic source."""
    with pytest.raises(SceneError, match=r"\[physics\] permeability = .*(needs 2|is not valid)"):
        parse_scene(scene(physics__permeability=perm))


def test_no_dirichlet_rows_where_the_problem_needs_them_is_refused(comm):
    """Dirichlet sides with no particle on them leave the problem singular: refused before the solve
    (was u = 0 or -3.5e9 with exit 0 for a rotated cloud)."""
    from meshless_plugin.operators import LinearProblem

    c = create_box_cloud([[0, 1], [0, 1]], [7, 7], smoothing_factor=1.2, comm=comm)
    none = np.zeros(c.n_owned, bool)
    with LinearProblem(c, 1.0, dirichlet=none, petsc_options={"ksp_type": "preonly", "pc_type": "lu"}) as lp:
        with pytest.raises(ValueError, match=r"dirichlet: no particle lies on the Dirichlet sides \(0 Dirichlet"):
            lp.solve()
