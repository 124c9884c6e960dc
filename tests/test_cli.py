"""``python -m meshless_plugin run`` writes the documented JSON record."""

import json
import tomllib
from pathlib import Path

import pytest
from mpi4py import MPI

from meshless_plugin.cli.main import main, scene_dir
from meshless_plugin.problems import load_scene

SHIPPED = sorted(p for p in scene_dir().glob("*.toml") if tomllib.loads(p.read_text()).get("task") != "impact")


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenes_are_valid(path):
    load_scene(path)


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
            '[solver]\nksp_type = "gmres"\npc_type = "ilu"\nksp_rtol = 1e-10\n'
            if comm.size == 1 else
            'name = "cli"\n[domain]\nbox = [[0, 1], [0, 1]]\n[particles]\nlayout = "perturbed"\nn = [13, 13]\n'
            'perturbation = 0.2\nseed = 1\n[physics]\npermeability = "1 + x*y"\n'
            '[exact]\nsolution = "np.exp(x) * y + 1"\n[boundary]\ndirichlet = ["xmin", "ymin"]\n'
            'neumann = ["xmax", "ymax"]\n[method]\nscheme = "m-sph-harmonic"\nkernel = "quintic"\n')
    comm.Barrier()
    assert main(["run", str(scene), "--json", str(out), "--quiet"]) == 0
    comm.Barrier()
    rec = json.loads(out.read_text())
    for key in ("scene", "method", "n_dofs", "n_ranks", "nnz", "memory", "diagnostics"):
        assert key in rec
    assert rec["n_dofs"] == 169 and rec["n_ranks"] == comm.size
    for key in ("l2_rel", "l2", "max_abs"):
        assert rec["error"][key] >= 0
    assert rec["error"]["l2_rel"] < 0.05  # 13 x 13 cloud, 20 % perturbation
    for key in ("assemble", "setup", "solve", "total"):
        assert rec["times"][key] >= 0
    assert rec["solver"]["converged"] is True and rec["solver"]["iterations"] > 0
    assert rec["method"]["scheme"] == "m-sph-harmonic" and rec["method"]["kernel"] == "quintic"


def test_operator_task_reports_the_laplacian_error():
    from meshless_plugin.problems import parse_scene, run_scene

    rec = run_scene(parse_scene({"name": "op", "task": "operator", "domain": {"box": [[2, 3], [2, 3]]},
                                 "particles": {"n": [21, 21], "smoothing_factor": 1.2},
                                 "exact": {"solution": "x**2 + y**2"}}))
    assert rec["solver"]["iterations"] == 0 and "l2" in rec["error"]
    # exact in the interior, not at the boundary: the error is small but not zero
    assert 0 < rec["error"]["l2"] < 4.0


@pytest.mark.parametrize("scheme,bound", [("m-sph", 2e-2), ("fem-p1", 1e-2), ("tpfa", 2e-2)])
def test_gmsh_scene_runs_every_method(scheme, bound):
    """The L-shaped gmsh scene (a non-box domain, with its corner singularity) through the runner."""
    import copy

    from meshless_plugin.problems import parse_scene, run_scene

    sc = load_scene(scene_dir() / "lshape_singular.toml")
    raw = copy.deepcopy(sc.raw)
    raw["domain"]["mesh_size"] = 0.2
    raw["method"]["scheme"] = scheme
    rec = run_scene(parse_scene(raw, sc.path))
    assert rec["solver"]["converged"]
    assert 0 < rec["error"]["l2_rel"] < bound
