
"""Impact scenes: every input answered before anything is built (issue 14), failure within one step
(issue 15 item 5): a guarded step, strict JSON, no non-finite output, exit 3 from both command lines."""

import copy
import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.impact.bodies import create_box_body
from meshless_plugin.impact.integrator import LeapfrogIntegrator, NonFiniteStateError, all_finite
from meshless_plugin.impact.materials import MATERIALS, check_material, get_material
from meshless_plugin.impact.output import write_vtu
from meshless_plugin.impact.scene import run_impact_scene, validate_scene
from meshless_plugin.impact.scheme import TLSPHScheme

SELF = MPI.COMM_SELF
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


_spec = importlib.util.spec_from_file_location("_tiny", Path(__file__).with_name("_tiny.py"))
_tiny = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_tiny)
tiny_scene = _tiny.tiny_scene


def strict_load(path):
    """json.load that refuses NaN / Infinity tokens."""
    def bad(tok):
        raise AssertionError(f"non-strict JSON token {tok} in {path}")
    with open(path) as fh:
        return json.load(fh, parse_constant=bad)


def _set(sc, path, value):
    node = sc
    for p in path[:-1]:
        node = node[p]
    if value is _DEL:
        del node[path[-1]]
    else:
        node[path[-1]] = value


_DEL = object()

# (path, value, text the message must hold: the key and the allowed range)
BAD = [
    (("bodies", 0, "perturbation"), "0.1", ["bodies[0].perturbation", "[0, 0.5"]),
    (("probes", "every"), 0, ["probes.every", "[1,"]),
    (("probes", "back_surface", "axis"), 7, ["probes.back_surface.axis", "[0, 1]"]),
    (("probes", "gauges", 0, "axis"), 7, ["probes.gauges[0].axis", "[0, 1]"]),
    (("bodies", 0, "across_axis"), 5, ["bodies[0].across_axis", "[0, 1]"]),
    (("bodies", 0, "material_overrides"), {"Y0": "big"}, ["bodies[0].material_overrides.Y0",
                                                          "number"]),
    (("output", "restart"), "no_such_checkpoint.npz", ["output.restart", "existing"]),
    (("name",), "a/b", ["'name'", "no '/'"]),
    (("dt_max",), 0.0, ["dt_max", "(0,"]),
    (("output", "check_every"), 0, ["output.check_every", "cannot be switched off"]),
    (("max_steps",), 0, ["max_steps", "[1,"]),
    (("bodies", 0, "material_overrides"), {"Y0": -1e8}, ["bodies[0].material", "Y0", "(0,"]),
    (("bodies", 0, "material_overrides"), {"c0": -10.0}, ["bodies[0].material", "c0", "(0,"]),
    (("bodies", 0, "material_overrides"), {"G": 0.0}, ["bodies[0].material", "G = 0", "(0,"]),
    (("bodies", 0, "material_overrides"), {"rho0": -2700.0}, ["rho0", "(0,"]),
    (("bodies", 0, "material_overrides"), {"rho0": 0.0}, ["rho0", "(0,"]),
    (("bodies", 0, "material_overrides"), {"Y0": math.inf}, ["Y0 = inf", "1e+30]"]),
    (("bodies", 0, "velocity"), [3e8, 0.0], ["bodies[0].velocity", "sound speed"]),
    (("bodies", 0, "velocity"), [math.nan, 0.0], ["bodies[0].velocity", "finite"]),
    (("bodies", 1, "lo"), [-0.3e-3, 0.0], ["bodies[0]", "bodies[1]", "overlap"]),
    (("t_end",), math.inf, ["t_end", "finite"]),
    (("dim",), True, ["dim"]),
    (("symmetry", "planes"), [[1, "x"]], ["symmetry.planes"]),
    (("output", "vtu_every"), -1, ["output.vtu_every", "[0,"]),
    (("output", "snapshots"), [math.nan], ["output.snapshots"]),
]
SPACING = [0.0, -1e-4, math.inf, math.nan, "1e-4"]


def _check_refused(sc, expect):
    msg = validate_scene(sc)
    assert msg is not None, "accepted"
    for e in expect:
        assert e in msg, (e, msg)
    with pytest.raises(ValueError) as err:  # refused by run_impact_scene before anything is built
        run_impact_scene(sc, None, comm=SELF)
    assert str(err.value) == msg


@pytest.mark.parametrize("path, value, expect", BAD, ids=[".".join(map(str, b[0])) + f"={b[1]!r}"
                                                          for b in BAD])
def test_bad_value_refused_with_key_and_range(path, value, expect):
    sc = tiny_scene()
    _set(sc, path, value)
    _check_refused(sc, expect)


@pytest.mark.parametrize("spacing", SPACING, ids=[repr(s) for s in SPACING])
def test_bad_spacing_refused(spacing):
    sc = tiny_scene()
    b = sc["bodies"][0]
    del b["particles_across"]
    b["spacing"] = spacing
    _check_refused(sc, ["bodies[0].spacing", "(0,"])


def test_too_many_particles_refused():
    sc = tiny_scene()
    b = sc["bodies"][1]
    del b["particles_across"]
    b["spacing"] = 1e-9
    _check_refused(sc, ["bodies[1]", "particles", "spacing"])


def test_touching_bodies_and_default_card_accepted():
    assert validate_scene(tiny_scene()) is None
    for m in MATERIALS.values():
        assert check_material(m) is None, m.name
    assert "D_star" in check_material(get_material("Ti", D_star=-1.0))


def _guarded_setup():
    bodies = [create_box_body("a", get_material("Al2024-T4"), [0.0, 0.0], [0.6e-3, 0.2e-3],
                              0.1e-3, [100.0, 0.0], 0.0, 0)]
    sc = TLSPHScheme()
    sc.setup(bodies, 2, [])
    return sc, LeapfrogIntegrator(sc)


@pytest.mark.parametrize("field", ["v", "u", "sigma"])
def test_guard_stops_the_step_before_any_search(field, monkeypatch):
    """A non-finite value entering a step is caught before the forces (and their contact search)."""
    sc, it = _guarded_setup()
    it.step()
    getattr(sc.state, field).reshape(-1)[3] = np.nan
    calls = []
    monkeypatch.setattr(sc, "compute_forces", lambda *a: calls.append(a))
    if field == "sigma":  # a stress that the update carries over: make the update produce it
        monkeypatch.setattr(sc, "compute_stress",
                            lambda dt: sc.state.sigma.reshape(-1).__setitem__(3, np.nan))
    with pytest.raises(NonFiniteStateError) as err:
        it.step()
    assert calls == [] and err.value.fields
    assert not all_finite(getattr(sc.state, field)) and all_finite(np.ones((4, 3)))


def test_guard_refuses_a_bad_time_step():
    _, it = _guarded_setup()
    it.dt = math.nan
    with pytest.raises(NonFiniteStateError, match="time step"):
        it.step()


def test_write_vtu_refuses_non_finite_fields(tmp_path):
    sc, _ = _guarded_setup()
    sc.state.p[0] = np.inf
    with pytest.raises(ValueError, match="pressure"):
        write_vtu(str(tmp_path / "x.vtu"), sc.state)
    assert os.listdir(tmp_path) == []


def _blowup(seed, tmp_path, vtu_every=1):
    sc = tiny_scene(t_end=2e-6)
    sc["scheme"] = {"cfl": 3.0}  # ten times the default cfl = 0.3: non-finite at ~0.86 us
    sc["bodies"][0]["perturbation"] = 0.05
    sc["bodies"][0]["seed"] = seed
    sc["output"] = {"progress": False, "png": False, "vtu_every": vtu_every, "check_every": 10**6,
                    "dir": str(tmp_path / "out")}
    return sc


def _assert_blowup_record(data, outdir):
    assert data["status"] == "nonfinite" and data["ended_by"] == "nonfinite"
    assert data["error"]["fields"] and data["error"]["message"].startswith("non-finite")
    import meshio

    pvd = open(os.path.join(outdir, "tiny.pvd")).read()
    listed = [f.split('"')[0] for f in pvd.split('file="')[1:]]
    assert listed and len(listed) == len(data["files"]["vtu"])
    for f in listed:  # every listed VTU is there and finite
        m = meshio.read(os.path.join(outdir, f))
        assert np.isfinite(m.points).all()
        assert all(np.isfinite(v).all() for v in m.point_data.values())
    on_disk = sorted(f for f in os.listdir(outdir) if f.endswith(".vtu"))
    assert on_disk == sorted(listed)  # no unlisted (non-finite) VTU, no temporary file
    assert not [f for f in os.listdir(outdir) if f.endswith(".tmp") or f.startswith(".")]
    assert os.path.getsize(os.path.join(outdir, "tiny_probes.csv")) > 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_blowup_ends_nonfinite_with_strict_json(seed, tmp_path):
    sc = _blowup(seed, tmp_path, vtu_every=7)  # vtu_every = 1 in the command-line test
    out = tmp_path / "r.json"
    with pytest.raises(RuntimeError, match="non-finite"):
        run_impact_scene(sc, str(out), comm=SELF)
    _assert_blowup_record(strict_load(out), str(tmp_path / "out"))


def _cli(args, tmp_path):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)


def _toml(v):
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return json.dumps(v)  # bool, int, finite float, string: the same token in TOML


def _write_scene(sc, path):
    """Top-level keys, [tables] and [[bodies]] as TOML (inline tables below that)."""
    lines = [f"{k} = {_toml(v)}" for k, v in sc.items() if not isinstance(v, (dict, list))
             or (isinstance(v, list) and k != "bodies")]
    for k, v in sc.items():
        if isinstance(v, dict):
            lines += [f"[{k}]"] + [f"{a} = {_toml(b)}" for a, b in v.items()]
    for b in sc["bodies"]:
        lines += ["[[bodies]]"] + [f"{a} = {_toml(x)}" for a, x in b.items()]
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


@pytest.mark.serial_only
@pytest.mark.parametrize("cmd", [["meshless_plugin.impact"], ["meshless_plugin", "run"]])
def test_both_command_lines_exit_3_on_blowup_and_2_on_a_bad_key(cmd, tmp_path):
    sc = _blowup(0, tmp_path)
    _write_scene(sc, str(tmp_path / "blow.toml"))
    r = _cli(cmd + ["blow.toml", "--json", "r.json"], tmp_path)
    assert r.returncode == 3, r.stderr[-2000:]
    assert "non-finite" in r.stderr
    _assert_blowup_record(strict_load(tmp_path / "r.json"), str(tmp_path / "out"))
    bad = copy.deepcopy(sc)
    bad["dt_max"] = 0.0
    bad["output"]["dir"] = str(tmp_path / "bad_out")
    _write_scene(bad, str(tmp_path / "bad.toml"))
    r = _cli(cmd + ["bad.toml", "--json", "bad.json"], tmp_path)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "dt_max" in r.stderr and "(0," in r.stderr
    assert not (tmp_path / "bad.json").exists() and not (tmp_path / "bad_out").exists()


def test_run_record_bounds_and_two_overrides_of_one_card(tmp_path):
    sc = tiny_scene(max_steps=5)
    sc["bodies"][0]["material"] = "Cu-OFHC"
    sc["bodies"][0]["material_overrides"] = {"Y0": 200e6}
    sc["bodies"][1]["material_overrides"] = {"Y0": 90e6}
    sc["output"]["dir"] = str(tmp_path / "o")
    out = tmp_path / "r.json"
    res = run_impact_scene(sc, str(out), comm=SELF)
    data = strict_load(out)
    assert res["status"] == data["status"] == "ok"
    assert data["steps"] == 5 and data["ended_by"] == "max_steps"
    assert [(m["body"], m["name"], m["Y0"]) for m in data["materials"]] == [
        ("flyer", "Cu-OFHC", 200e6), ("target", "Cu-OFHC", 90e6)]
    assert all(m["D_star"] is None for m in data["materials"])  # inf (no fracture) is null


TI64 = {"name": "my-Ti64", "rho0": 4419.0, "G": 41.9e9, "c0": 5130.0, "S1": 1.028, "gamma0": 1.23,
        "a": 0.17, "Y0": 1.33e9}


def test_material_from_scratch_equals_the_shipped_card():
    sc = tiny_scene(materials=[dict(TI64, cv=526.0, alpha_v=2.6e-5)])
    sc["bodies"][0]["material"] = "my-Ti64"
    assert validate_scene(sc) is None
    from meshless_plugin.impact.scene import scene_materials

    mine = scene_materials(sc)["my-Ti64"]
    ship = get_material("Ti-6Al-4V")
    for k in ("rho0", "G", "c0", "S1", "gamma0", "a", "Y0", "Ep", "cv", "alpha_v", "D_star"):
        assert getattr(mine, k) == getattr(ship, k), k
    assert mine.HEL == ship.HEL and check_material(ship) is None


@pytest.mark.parametrize("table, expect", [
    ({"name": "x", "rho0": 4419.0, "G": 41.9e9, "c0": 5130.0}, ["materials[0]", "S1"]),
    (dict(TI64, c0="fast"), ["materials[0].c0", "m/s", "(0,"]),
    (dict(TI64, Y0=-1.0), ["materials[0]", "Y0", "Pa", "(0,"]),
    (dict(TI64, rho0=0.0), ["materials[0]", "rho0", "kg/m^3"]),
    (dict(TI64, D_star=-5.0), ["materials[0]", "D_star", "J/kg"]),
    (dict(TI64, name="Cu-OFHC"), ["materials[0].name", "already a card"]),
    (dict(TI64, colour=1), ["materials[0].colour"]),
    ({"name": "y", "base": "Steel"}, ["materials[0].base", "Cu-OFHC"]),
])
def test_bad_material_table_refused_with_key_and_unit(table, expect):
    sc = tiny_scene(materials=[table])
    _check_refused(sc, expect)


def test_material_from_a_base_card_in_a_run(tmp_path):
    sc = tiny_scene(max_steps=3, materials=[{"name": "soft-Cu", "base": "Cu-OFHC", "Y0": 60e6}])
    sc["bodies"][1]["material"] = "soft-Cu"
    sc["output"]["dir"] = str(tmp_path / "o")
    run_impact_scene(sc, str(tmp_path / "r.json"), comm=SELF)
    mats = strict_load(tmp_path / "r.json")["materials"]
    assert mats[1]["name"] == "soft-Cu" and mats[1]["Y0"] == 60e6
    assert mats[1]["rho0"] == get_material("Cu-OFHC").rho0


@pytest.mark.parametrize("key, value, expect", [
    ("fracture", [1, 2, 3], "true or false"), ("heating", 1.0, "true or false"),
    ("h_factor", 1e-30, "[0.8, 3]"), ("h_factor", 1e300, "[0.8, 3]"), ("cfl", 0.0, "(0, 10]"),
    ("alpha_q", math.nan, "finite"), ("contact_every", 0, "[1, 1000]"),
    ("kernel", 1e-30, "cubic"),
])
def test_bad_scheme_option_refused(key, value, expect):
    """Found by the seeded mutation fuzzer: these reached the set-up (TypeError, MemoryError,
    an empty contact reduction)."""
    sc = tiny_scene()
    sc["scheme"][key] = value
    _check_refused(sc, [f"scheme.{key}", expect])


def test_huge_body_from_a_far_corner_refused():
    """Fuzzer: lo[2] = -1 m on a 3D bar of 0.04 mm spacing (6e5 particles) went to std::bad_alloc
    in the KD-tree under a 6 GB limit; here 1.35e6 particles."""
    sc = tiny_scene(dim=3)
    sc["bodies"][0].update(lo=[-10.0, 0.0, 0.0], hi=[0.0, 0.2e-3, 0.2e-3], velocity=[300.0, 0, 0])
    sc["bodies"][1].update(lo=[0.0, 0.0, 0.0], hi=[1.2e-3, 0.2e-3, 0.2e-3])
    sc["probes"]["gauges"][0]["point"] = [0.6e-3, 0.1e-3, 0.1e-3]
    sc["symmetry"]["planes"] = []
    _check_refused(sc, ["particles", "spacing"])


def test_body_across_a_symmetry_plane_refused():
    """Fuzzer (seed 2): a target from y = -1 m across the plane y = 0 went non-finite at step 2."""
    sc = tiny_scene()
    sc["bodies"][1]["lo"] = [0.0, -1e-4]
    _check_refused(sc, ["bodies[1].lo", "symmetry.planes", "[1, 0.0]"])


def test_body_thinner_than_its_spacing_refused():
    """Fuzzer: hi[1] = 7 m with particles_across = 3 gave a spacing of 2.3 m on a 0.6 mm flyer
    (one particle along x) and a std::bad_alloc in the pair search."""
    sc = tiny_scene()
    sc["bodies"][0]["hi"] = [0.0, 7.0]
    _check_refused(sc, ["bodies[0]", "larger than the body along axis 0"])


def test_interrupt_during_a_run_leaves_a_json_that_says_so(tmp_path, monkeypatch):
    """SIGINT (KeyboardInterrupt, or the CLI's RunStopped) inside a step: strict JSON with
    status 'stopped' written, then the interrupt raised as it was."""
    real = LeapfrogIntegrator.step

    def step(self):
        if self.scheme.state.step == 4:
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(LeapfrogIntegrator, "step", step)
    sc = tiny_scene()
    sc["output"]["dir"] = str(tmp_path / "o")
    with pytest.raises(KeyboardInterrupt):
        run_impact_scene(sc, str(tmp_path / "r.json"), comm=SELF)
    data = strict_load(tmp_path / "r.json")
    assert data["status"] == data["ended_by"] == "stopped" and data["steps"] == 4
    assert "KeyboardInterrupt" in data["error"]["message"]
