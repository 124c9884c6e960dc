
"""Scenes: validation, a small end-to-end run with JSON/CSV/PNG/VTU, checkpoint/restart and the
non-finite guard."""

import copy
import importlib.util
import json
import os
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.impact.scene import SCENE_DIR, load_scene, run_impact_scene, validate_scene

SELF = MPI.COMM_SELF


_spec = importlib.util.spec_from_file_location("_tiny", Path(__file__).with_name("_tiny.py"))
_tiny = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_tiny)


def tiny_scene(**kw):
    return _tiny.tiny_scene({"progress": False, "png": True, "vtu_every": 50}, **kw)


@pytest.mark.parametrize("path, value, key", [
    (("colour",), 1, "colour"),
    (("bodies", 0, "colour"), 1, "bodies[0].colour"),
    (("scheme", "viscosity"), 1.0, "viscosity"),
    (("probes", "gauges", 0, "where"), 1, "probes.gauges[0].where"),
    (("output", "format"), "x", "output.format"),
    (("bodies", 1, "material"), "unobtainium", "unobtainium"),
    (("dim",), 4, "dim"),
    (("scheme", "return_order"), 3, "return_order"),
    (("scheme", "av_heating"), 1, "av_heating"),
])
def test_bad_keys_are_named(path, value, key):
    sc = tiny_scene()
    node = sc
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    msg = validate_scene(sc)
    assert msg is not None and key in msg
    with pytest.raises(ValueError, match=key.replace("[", r"\[").replace("]", r"\]")):
        run_impact_scene(sc, None, comm=SELF)


@pytest.mark.parametrize("fname", sorted(os.listdir(SCENE_DIR)))
def test_shipped_scenes_validate(fname):
    sc = load_scene(os.path.join(SCENE_DIR, fname))
    assert sc["task"] == "impact"
    assert validate_scene(sc) is None


def test_tiny_run_writes_outputs(tmp_path):
    out = tmp_path / "tiny.json"
    sc = tiny_scene(output={"progress": False, "png": True, "vtu_every": 40,
                            "dir": str(tmp_path / "o")})
    res = run_impact_scene(sc, str(out), comm=SELF)
    assert res["status"] == "ok"
    data = json.loads(out.read_text())
    t = np.array(data["probes"]["t"])
    v = np.array(data["probes"]["back_surface_velocity"])
    s = np.array(data["probes"]["gauge_mid_stress"])
    assert t.size == v.size == s.size > 10 and np.all(np.diff(t) > 0)
    assert s.max() > 1e9  # the shock passed the gauge
    assert os.path.exists(data["files"]["csv"])
    assert any(f.endswith("_probes.png") for f in data["files"]["png"])
    import meshio
    vtus = data["files"]["vtu"]
    m = meshio.read(vtus[-1])
    assert m.points.shape[0] == data["n_particles"] and "velocity" in m.point_data
    assert (tmp_path / "o" / "tiny.pvd").exists()
    assert data["energy"]["max_rel_drift"] < 0.01


def test_restart_reproduces_uninterrupted_run(tmp_path):
    base = tiny_scene(t_end=0.2e-6, max_steps=60)
    base["output"] = {"progress": False, "png": False, "dir": str(tmp_path / "a"),
                      "checkpoint_every": 30}
    full = run_impact_scene(copy.deepcopy(base), None, comm=SELF)
    ck = full["files"]["checkpoints"][0]
    rs = copy.deepcopy(base)
    rs["output"] = {"progress": False, "png": False, "dir": str(tmp_path / "b"), "restart": ck}
    again = run_impact_scene(rs, None, comm=SELF)
    assert again["steps"] == full["steps"] == 60
    for key in ("t", "back_surface_velocity", "gauge_mid_stress", "energy_total"):
        assert np.array_equal(np.array(again["probes"][key]), np.array(full["probes"][key])), key


def test_nonfinite_state_stops_and_names_fields(tmp_path):
    sc = tiny_scene(t_end=50e-6)
    sc["scheme"] = {"cfl": 3.0}
    sc["output"] = {"progress": False, "png": False, "dir": str(tmp_path), "check_every": 1}
    out = tmp_path / "bad.json"
    with pytest.raises(RuntimeError, match="non-finite"):
        run_impact_scene(sc, str(out), comm=SELF)
    data = json.loads(out.read_text())
    assert data["status"] == "nonfinite"
    assert data["error"]["fields"] and data["error"]["particles"]
    assert np.all(np.isfinite(data["probes"]["t"]))
