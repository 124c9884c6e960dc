"""The command lines: ``python -m meshless_plugin`` (run, compare, scenes) and ``python -m
meshless_plugin.impact``: the documented JSON record, clean help, and clean answers to bad input."""

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from mpi4py import MPI

from meshless_plugin.cli.main import build_parser, main
from meshless_plugin.io.scenes import SceneFileError, read_scene_toml, resolve_scene, shipped_scenes
from meshless_plugin.problems import load_scene, scene_dir

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(p for p in scene_dir().glob("*.toml") if tomllib.loads(p.read_text()).get("task") != "impact")
RST = re.compile(r"``|:func:|:mod:|:class:|:data:|:meth:|\.\. ")


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenes_are_valid(path):
    load_scene(path)


def test_shipped_scene_names_resolve():
    assert resolve_scene("dirichlet_4_82") == scene_dir() / "dirichlet_4_82.toml"
    assert load_scene("dirichlet_4_82.toml").name == load_scene(scene_dir() / "dirichlet_4_82.toml").name
    impact = resolve_scene("plate_impact_al_cu_450", "impact")
    assert impact.parent.name == "scenes" and impact.parent.parent.name == "impact"
    assert {p.stem for p in shipped_scenes()} >= {"dirichlet_4_82", "plate_impact_al_cu_450"}
    with pytest.raises(SceneFileError, match=r"no_such_scene.*no shipped scene of that name.*dirichlet_4_82"):
        resolve_scene("no_such_scene")
    with pytest.raises(SceneFileError, match="no shipped scene"):
        resolve_scene("plate_impact_al_cu_450", "darcy")  # an impact scene is not a Darcy one


def test_scene_file_errors_are_clean(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(SceneFileError, match=r"bad.toml: not valid TOML"):
        read_scene_toml(bad)
    with pytest.raises(SceneFileError, match="is not a file"):
        read_scene_toml(tmp_path)


def _help_texts(parser):
    """The help of a parser and of each of its subcommands."""
    out = {parser.prog: parser.format_help()}
    for action in parser._actions:
        if action.__class__.__name__ == "_SubParsersAction":
            for name, sub in action.choices.items():
                out[name] = sub.format_help()
    return out


def _check_help(parser):
    for name, text in _help_texts(parser).items():
        assert not RST.search(text), f"RST markup in the help of {name}:\n{text}"
    for action in parser._actions:
        assert action.help, f"{parser.prog}: argument {action.dest} has no help"
        if action.__class__.__name__ == "_SubParsersAction":
            for sub in action.choices.values():
                _check_help(sub)


def test_help_reads_cleanly():
    from meshless_plugin.impact.__main__ import build_parser as impact_parser

    _check_help(build_parser())
    _check_help(impact_parser())
    assert "Exit codes" in build_parser().format_help()


@pytest.mark.serial_only
@pytest.mark.parametrize("module", ["meshless_plugin", "meshless_plugin.impact"])
def test_help_and_version_from_a_shell(module):
    import meshless_plugin

    r = subprocess.run([sys.executable, "-m", module, "--version"], capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    assert r.returncode == 0 and meshless_plugin.__version__ in r.stdout
    r = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    assert r.returncode == 0 and "usage: python -m " + module in r.stdout and not RST.search(r.stdout)


@pytest.mark.serial_only
def test_impact_cli_missing_file_and_bad_override_are_clean(tmp_path, capsys):
    from meshless_plugin.impact.__main__ import main as impact_main

    assert impact_main([str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err
    assert "missing.toml" in err and "no shipped scene" in err and "Traceback" not in err
    assert impact_main(["plate_impact_al_cu_450", "--set", "t_end"]) == 2
    assert "--set needs key=value" in capsys.readouterr().err
    assert impact_main(["plate_impact_al_cu_450", "--set", "bodies.7.velocity=[1,0,0]"]) == 2
    assert "no such place" in capsys.readouterr().err


@pytest.mark.serial_only
def test_impact_cli_resolves_a_shipped_name(tmp_path, capsys):
    """A shipped impact scene by name, cut to a few steps, through the stand-alone runner."""
    from meshless_plugin.impact.__main__ import main as impact_main

    out = tmp_path / "r.json"
    code = impact_main(["plate_impact_al_cu_450", "--json", str(out), "--set", "max_steps=3",
                        "--set", "output.progress=false", "--set", "output.png=false",
                        "--set", f"output.dir='{tmp_path / 'o'}'", "--set", "bodies.0.particles_across=2",
                        "--set", "bodies.1.particles_across=2"])
    assert code == 0, capsys.readouterr().err
    assert json.loads(out.read_text())["status"] == "ok"


@pytest.mark.serial_only
def test_cli_missing_scene_and_bad_scene_exit_2_and_write_nothing(tmp_path: Path, capsys):
    out = tmp_path / "out.json"
    assert main(["run", str(tmp_path / "nope.toml"), "--json", str(out)]) == 2
    assert "nope.toml" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[domain]\nbox = [[0, 1], [0, 1]]\n[particles]\nn = [5, 5]\nlayout = "hex"\n')
    assert main(["run", str(bad), "--json", str(out)]) == 2
    assert "[particles] layout = 'hex'" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.glob(".out.json*"))
    assert main(["run", "dirichlet_4_82", "--json", str(out), "--quiet"]) == 0  # a shipped name
    assert json.loads(out.read_text())["scene"] == "dirichlet_4_82"


def test_scenes_lists_both_kinds(capsys):
    assert main(["scenes", "--kind", "impact"]) == 0
    listed = capsys.readouterr().out
    assert "plate_impact_al_cu_450" in listed and "dirichlet_4_82" not in listed


def test_run_writes_the_json_record(tmp_path_factory):
    comm = MPI.COMM_WORLD
    out = Path(comm.bcast(str(tmp_path_factory.mktemp("cli")) if comm.rank == 0 else None)) / "r.json"
    scene = out.parent / "s.toml"
    if comm.rank == 0:
        scene.write_text(
            'name = "cli"\n[domain]\nbox = [[0, 1], [0, 1]]\n[particles]\nlayout = "perturbed"\nn = [13, 13]\n'
            'perturbation = 0.2\nseed = 1\n[physics]\npermeability = "1 + x*y"\n'
            '[exact]\nsolution = "np.exp(x) * y + 1"\n[boundary]\ndirichlet = ["xmin", "ymin"]\n'
            'neumann = ["xmax", "ymax"]\n[method]\nscheme = "m-sph-harmonic"\nkernel = "quintic"\n'
            + ('[solver]\nksp_type = "gmres"\npc_type = "ilu"\nksp_rtol = 1e-10\n' if comm.size == 1 else ""))
    comm.Barrier()
    assert main(["run", str(scene), "--json", str(out), "--quiet"]) == 0
    comm.Barrier()
    rec = json.loads(out.read_text())
    for key in ("scene", "method", "n_dofs", "n_ranks", "nnz", "memory", "diagnostics"):
        assert key in rec
    assert rec["n_dofs"] == 169 and rec["n_ranks"] == comm.size
    for key in ("l2_rel", "l2_rel_4_81", "l2", "max_abs"):
        assert rec["error"][key] >= 0
    assert rec["error"]["measured_at"] == "non-Dirichlet"
    assert rec["error"]["l2_rel"] < 0.05  # 13 x 13 cloud, 20 % perturbation
    steps = ("cloud", "coefficient", "assemble", "rhs", "setup", "solve")
    for key in steps + ("total", "wall"):
        assert rec["times"][key] >= 0
    # each rank's total is the sum of its steps; the record holds the maximum over ranks of each
    assert rec["times"]["total"] <= sum(rec["times"][k] for k in steps) * (1 + 1e-12)
    assert rec["times"]["total"] >= max(rec["times"][k] for k in steps)
    assert rec["solver"]["converged"] is True and rec["solver"]["iterations"] > 0
    assert rec["method"]["scheme"] == "m-sph-harmonic" and rec["method"]["kernel"] == "quintic"


def test_operator_task_reports_the_laplacian_error():
    from meshless_plugin.problems import parse_scene, run_scene

    res = run_scene(parse_scene({"name": "op", "task": "operator", "domain": {"box": [[2, 3], [2, 3]]},
                                 "particles": {"n": [21, 21], "smoothing_factor": 1.2},
                                 "exact": {"solution": "x**2 + y**2"}}))
    rec = res.record
    assert rec["solver"]["iterations"] == 0 and "l2" in rec["error"]
    assert res.solution is None and res.cloud is not None
    # exact in the interior, not at the boundary: the error is small but not zero
    assert 0 < rec["error"]["l2"] < 4.0


@pytest.mark.parametrize("scheme,bound", [("m-sph", 2e-2), ("fem-p1", 1e-2), ("tpfa", 2e-2)])
def test_gmsh_scene_runs_every_method(scheme, bound):
    """The L-shaped gmsh scene (a non-box domain, with its corner singularity) through the runner."""
    import copy

    from meshless_plugin.problems import parse_scene, run_scene

    sc = load_scene("lshape_singular")
    raw = copy.deepcopy(sc.raw)
    raw["domain"]["mesh_size"] = 0.2
    raw["method"]["scheme"] = scheme
    rec = run_scene(parse_scene(raw, sc.path)).record
    assert rec["solver"]["converged"]
    assert 0 < rec["error"]["l2_rel"] < bound


def test_compare_charges_the_cheapest_run_that_reaches_a_target():
    from meshless_plugin.problems.compare import _threshold_costs

    recs = [{"error": {"l2_rel": e}, "times": {"total": t}} for e, t in ((1e-1, 1.0), (1e-3, 10.0), (1e-5, 5.0))]
    c = _threshold_costs(recs)
    assert c["1e-02"] == pytest.approx(10 ** 0.5)  # interpolated between the first two runs
    assert c["1e-04"] == 5.0  # the finest run is also the cheapest that reaches 1e-4
    assert _threshold_costs(recs[:1])["1e-02"] is None


def test_run_writes_vtu_and_png_atomically_and_refuses_a_bad_path_on_every_rank(tmp_path_factory):
    comm = MPI.COMM_WORLD
    base = Path(comm.bcast(str(tmp_path_factory.mktemp("out")) if comm.rank == 0 else None))
    scene = base / "s.toml"
    blocker = base / "file"

    def write(vtu, png):
        if comm.rank == 0:
            scene.write_text('name = "o"\n[domain]\nbox = [[0, 1], [0, 1]]\n[particles]\nn = [9, 9]\n'
                             '[exact]\nsolution = "1 + x*y"\n'
                             f'[output]\nvtu = "{vtu}"\npng = "{png}"\n')
            blocker.write_text("not a folder")
        comm.Barrier()

    write(base / "u.vtu", base / "u.png")
    assert main(["run", str(scene), "--quiet"]) == 0
    comm.Barrier()
    assert (base / "u.vtu").stat().st_size > 0 and (base / "u.png").read_bytes()[:4] == b"\x89PNG"
    assert not list(base.glob(".u*"))  # no temporary file left
    write(blocker / "u.vtu", base / "v.png")  # a folder that is a file
    assert main(["run", str(scene), "--quiet"]) == 2  # on every rank, not only rank 0
    write(base / "u.txt", base / "v.png")
    assert main(["run", str(scene), "--quiet"]) == 2


# ---------------------------------------------------------------------------------------------------
# Issue 14: exit codes, credible results only, bounded and interruptible runs.

SMALL = {"name": "small", "domain": {"box": [[0.0, 1.0], [0.0, 1.0]]}, "particles": {"n": [9, 9]},
         "exact": {"solution": "1 + x + 2*y"}}
#: a KSP that never converges on its own (Richardson with a tiny step): stopped by time or signal
SLOW = {**SMALL, "particles": {"n": [21, 21]},
        "solver": {"ksp_type": "richardson", "ksp_richardson_scale": 1e-9, "pc_type": "none", "ksp_rtol": 1e-300,
                   "ksp_atol": 1e-300, "ksp_max_it": 10**9}}


def _folder(tmp_path_factory):
    comm = MPI.COMM_WORLD
    return Path(comm.bcast(str(tmp_path_factory.mktemp("cli14")) if comm.rank == 0 else None))


def _scene_file(folder, table, name="s.toml"):
    from meshless_plugin.io import write_scene_toml

    if MPI.COMM_WORLD.rank == 0:
        write_scene_toml(folder / name, table)
    MPI.COMM_WORLD.Barrier()
    return folder / name


def _record(path):
    MPI.COMM_WORLD.Barrier()
    return json.loads(path.read_text())  # strict: json.loads rejects nothing, so check the tokens too


def test_exit_codes_are_documented_in_one_place():
    from meshless_plugin.cli.main import EPILOG, EXIT_CODES

    doc = (ROOT / "docs" / "exit_codes.md").read_text().replace("`", "")
    rows = dict(re.findall(r"^\| (\d+) \| (.*) \|$", doc, re.M))
    assert sorted(int(k) for k in rows) == sorted(EXIT_CODES)
    for code, meaning in EXIT_CODES.items():
        assert rows[str(code)].startswith(re.split(r"[:;(]", meaning)[0].strip()), code
        assert f"{code} " in EPILOG
    assert "Exit codes:" in build_parser().format_help()


def test_a_credible_run_exits_0_with_its_checks(tmp_path_factory):
    folder = _folder(tmp_path_factory)
    out = folder / "r.json"
    assert main(["run", str(_scene_file(folder, SMALL)), "--json", str(out), "--quiet"]) == 0
    rec = _record(out)
    assert rec["status"] == "ok" and all(rec["checks"].values()) and set(rec["checks"]) >= {
        "converged", "residual", "finite", "error_finite"}
    s = rec["solver"]
    assert s["true_residual"] <= s["residual_tolerance"] and s["max_it"] == 2000 and s["credible"] is True


def test_a_result_that_is_not_credible_exits_3_and_says_which_check(tmp_path_factory, capsys):
    """preonly + jacobi 'converges' (CONVERGED_ITS) after one sweep: the true residual says otherwise."""
    folder = _folder(tmp_path_factory)
    out = folder / "r.json"
    table = {**SMALL, "solver": {"ksp_type": "preonly", "pc_type": "jacobi"}, "output": {"vtu": str(folder / "u.vtu")}}
    assert main(["run", str(_scene_file(folder, table)), "--json", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err
    rec = _record(out)
    assert rec["status"] == "failed" and rec["failed_checks"] == ["residual"] and rec["solver"]["converged"]
    if MPI.COMM_WORLD.rank == 0:
        assert "not credible: the true residual" in err and "no VTU/PNG written" in err
    assert not (folder / "u.vtu").exists()
    # not converged (max_it = 1)
    table = {**SMALL, "solver": {"ksp_type": "gmres", "pc_type": "none", "ksp_max_it": 1}}
    assert main(["run", str(_scene_file(folder, table)), "--json", str(out), "--quiet"]) == 3
    assert "converged" in _record(out)["failed_checks"]


def test_an_internal_error_exits_4_naming_the_exception(tmp_path_factory, capsys, monkeypatch):
    import meshless_plugin.problems as problems

    def broken(*a, **k):
        raise TypeError("a bug")

    monkeypatch.setattr(problems, "run_scene", broken)
    folder = _folder(tmp_path_factory)
    out = folder / "r.json"
    assert main(["run", str(_scene_file(folder, SMALL)), "--json", str(out)]) == 4
    err = capsys.readouterr().err
    if MPI.COMM_WORLD.rank == 0:
        assert "internal error: TypeError: a bug" in err and "Traceback" not in err
    rec = _record(out)
    assert rec["status"] == "error" and rec["exception"] == "TypeError"


def test_time_limit_stops_the_solve_on_every_rank(tmp_path_factory):
    folder = _folder(tmp_path_factory)
    out = folder / "r.json"
    import time

    t0 = time.perf_counter()
    assert main(["run", str(_scene_file(folder, SLOW)), "--json", str(out), "--quiet", "--time-limit", "3"]) == 124
    assert time.perf_counter() - t0 < 30
    rec = _record(out)
    assert rec["status"] == "stopped" and rec["stopped_by"] == "time limit"


@pytest.mark.parametrize("sig,code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_signal_stops_the_solve_cleanly_with_a_json(sig, code, tmp_path_factory):
    """The signal arrives during the KSP (every rank sends it to itself): it stops at the next iteration
    on all ranks together, exit 128 + signal, JSON status 'stopped'."""
    import os
    import signal
    import threading

    folder = _folder(tmp_path_factory)
    out = folder / "r.json"
    path = _scene_file(folder, SLOW)
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    timer = threading.Timer(4.0, os.kill, (os.getpid(), getattr(signal, sig)))
    timer.start()
    try:
        assert main(["run", str(path), "--json", str(out), "--quiet"]) == code
    finally:
        timer.cancel()
    rec = _record(out)
    assert rec["status"] == "stopped" and rec["stopped_by"] == sig
    assert {s: signal.getsignal(s) for s in before} == before  # handlers restored


def test_command_line_size_and_time_arguments_are_checked(capsys):
    for argv in (["run", "x", "--max-memory", "lots"], ["run", "x", "--max-memory", "0"],
                 ["run", "x", "--time-limit", "-1"], ["run", "x", "--time-limit", "nan"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
        assert "expected a" in capsys.readouterr().err
    from meshless_plugin.cli.main import _parse_size

    assert _parse_size("8G") == 8 * 2**30 and _parse_size("512M") == 512 * 2**20 and _parse_size("2e9") == 2e9
