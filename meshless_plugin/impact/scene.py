"""TOML scenes of the impact module and their runner, :func:`run_impact_scene`.

A scene (``task = "impact"``) names the bodies (boxes or gmsh geometries, a material card, an
initial velocity), the symmetry planes, the scheme options (only the physics it enables --
``damage``, ``heating``, ``fracture`` -- is allocated and run), the probes and the output.
See ``meshless_plugin/impact/scenes/*.toml`` and ``docs/reports/impact.md``.
"""

from __future__ import annotations

import logging
import math
import os
import time
from typing import Any

import numba
import numpy as np

from .._parallel import raise_collectively
from ..io import write_json_atomic
from ..io.scenes import read_scene_toml
from ..kernels import KERNELS
from .bodies import Body, create_box_body, create_gmsh_body
from .integrator import LeapfrogIntegrator, NonFiniteStateError
from .materials import MATERIALS, PARAM_RANGES, Material, check_material, get_material
from .output import (
    load_checkpoint,
    plot_fields,
    plot_probes,
    save_checkpoint,
    write_csv,
    write_pvd,
    write_vtu,
)
from .probes import BackSurfaceProbe, GaugeProbe, ProbeSet, plateau
from .scheme import TLSPHScheme

__all__ = ["run_impact_scene", "load_scene", "validate_scene", "scene_materials", "SCENE_DIR"]

logger = logging.getLogger(__name__)

SCENE_DIR = os.path.join(os.path.dirname(__file__), "scenes")

_TOP = {"task", "name", "description", "dim", "t_end", "max_steps", "dt_max", "scheme", "bodies",
        "symmetry", "probes", "output", "threads", "reference", "materials"}
_BODY = {"name", "material", "material_overrides", "shape", "lo", "hi", "spacing",
         "particles_across", "across_axis", "velocity", "perturbation", "seed", "geometry",
         "mesh_size"}
_PROBES = {"back_surface", "gauges", "every"}
_BACK = {"body", "axis"}
_GAUGE = {"name", "body", "point", "axis"}
_OUTPUT = {"dir", "vtu_every", "png", "fields", "progress", "checkpoint_every", "restart",
           "check_every", "snapshots"}
_SYM = {"planes"}


def load_scene(path: str) -> dict[str, Any]:
    """Read an impact scene TOML file, by path or by the name of a shipped scene (``SCENE_DIR``).

    Raises ``ValueError`` (:class:`~meshless_plugin.io.scenes.SceneFileError`) naming the file when
    it is missing, unreadable or not valid TOML.
    """
    return read_scene_toml(path, "impact")[0]


def _unknown(where: str, d: Any, allowed: set[str]) -> str | None:
    if not isinstance(d, dict):
        return f"scene key {where!r} must be a table, got {type(d).__name__}"
    bad = sorted(set(d) - allowed)
    if bad:
        return (f"unknown scene key(s) {', '.join(where + '.' + b if where else b for b in bad)}"
                f"; allowed here: {', '.join(sorted(allowed))}")
    return None


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _num(key: str, v: Any, lo: float = -math.inf, hi: float = math.inf, *,
         lo_open: bool = False, finite: bool = True) -> str | None:
    """None when ``v`` is a (finite) number in the range, else a message naming ``key``."""
    rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{']' if hi < math.inf else ')'}"
    if not _is_num(v) or (finite and not math.isfinite(v)) or math.isnan(v):
        return f"scene key {key!r} must be a finite number in {rng}, got {v!r}"
    if v < lo or v > hi or (lo_open and v == lo):
        return f"scene key {key!r} must be in {rng}, got {v!r}"
    return None


def _int(key: str, v: Any, lo: int, hi: int) -> str | None:
    if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
        return f"scene key {key!r} must be an integer in [{lo}, {hi}], got {v!r}"
    return None


def _vec(key: str, v: Any, dim: int) -> str | None:
    if (not isinstance(v, list) or len(v) != dim
            or not all(_is_num(x) and math.isfinite(x) for x in v)):
        return f"scene key {key!r} must be a list of {dim} finite numbers, got {v!r}"
    return None


#: refused above this many particles in all (the run is replicated on every rank; the set-up's
#: pair search takes about 10 kB per particle in 3D, so 1e6 particles need ~10 GB)
MAX_PARTICLES = 1_000_000
#: allowed ranges of the numeric scheme options (bool options must be true or false)
_SCHEME_RANGES = {"h_factor": (0.8, 3.0), "alpha_q": (0.0, 10.0), "beta_q": (0.0, 10.0),
                  "alpha_pi": (0.0, 10.0), "hourglass": (0.0, 10.0),
                  "contact_stiffness": (0.0, 100.0), "cfl": (0.0, 10.0)}
#: default bound on the number of steps (the ``max_steps`` key overrides it)
MAX_STEPS = 10_000_000
_NAME_OK = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.-+")


def _body_count(b: dict[str, Any], dim: int) -> float:
    lo, hi = np.asarray(b["lo"], float), np.asarray(b["hi"], float)
    if "spacing" in b:
        dx = float(b["spacing"])
    else:
        dx = (hi[b.get("across_axis", 1)] - lo[b.get("across_axis", 1)]) / b["particles_across"]
    return float(np.prod(np.ceil((hi - lo) / dx - 1e-9)))


_MAT_REQUIRED = ("rho0", "G", "c0", "S1")


def scene_materials(scene: dict[str, Any]) -> dict[str, Material] | str:
    """The cards of the scene's ``[[materials]]`` tables, or a message naming the bad key.

    Each table has a ``name`` (letters, digits, ``_ . - +``; not a shipped card's name), an
    optional ``base`` (a shipped card to start from) and parameters of
    :class:`~meshless_plugin.impact.materials.Material` in SI units; without ``base`` the
    parameters ``rho0, G, c0, S1`` are required and the others take the dataclass defaults
    (no damage, no fracture). Every value is checked for its type and its range
    (:data:`~meshless_plugin.impact.materials.PARAM_RANGES`, units included in the message)."""
    tabs = scene.get("materials", [])
    if not isinstance(tabs, list):
        return "scene key 'materials' must be an array of tables ([[materials]])"
    cards: dict[str, Material] = {}
    allowed = set(PARAM_RANGES) | {"name", "base", "notes"}
    for i, t in enumerate(tabs):
        where = f"materials[{i}]"
        msg = _unknown(where, t, allowed)
        if msg:
            return msg
        name = t.get("name")
        if not isinstance(name, str) or not name or not set(name) <= _NAME_OK:
            return (f"scene key '{where}.name' must be a string of letters, digits and _ . - +, "
                    f"got {name!r}")
        if name in MATERIALS or name in cards:
            return (f"scene key '{where}.name': {name!r} is already a card "
                    f"({', '.join([*MATERIALS, *cards])}); use 'base' to start from one")
        params = {k: v for k, v in t.items() if k not in ("name", "base", "notes")}
        for k, v in params.items():
            lo, hi, lo_open, unit = PARAM_RANGES[k]
            if not _is_num(v):
                return (f"scene key '{where}.{k}' must be a number [{unit}] in "
                        f"{'(' if lo_open else '['}{lo:g}, {hi:g}], got {type(v).__name__} {v!r}")
        if not isinstance(t.get("notes", ""), str):
            return f"scene key '{where}.notes' must be a string, got {t['notes']!r}"
        if "base" in t:
            if t["base"] not in MATERIALS:
                return (f"scene key '{where}.base' must name a shipped card "
                        f"({', '.join(MATERIALS)}), got {t['base']!r}")
            mat = MATERIALS[t["base"]].with_overrides(name=name, **params)
        else:
            missing = [k for k in _MAT_REQUIRED if k not in params]
            if missing:
                return (f"scene key '{where}': a material from scratch needs "
                        f"{', '.join(missing)} (or 'base' = a shipped card)")
            mat = Material(name=name, **params)
        if "notes" in t:
            mat = mat.with_overrides(notes=t["notes"])
        msg = check_material(mat)
        if msg:
            return f"scene key '{where}': {msg}"
        cards[name] = mat
    return cards


def _validate_body(b: dict[str, Any], where: str, dim: int,
                   cards: dict[str, Material] | None = None) -> str | None:
    msg = _unknown(where, b, _BODY)
    if msg:
        return msg
    if not isinstance(b.get("name", ""), str):
        return f"scene key '{where}.name' must be a string, got {b['name']!r}"
    if not isinstance(b.get("material"), str):
        return f"scene key '{where}.material' must name a material card, got {b.get('material')!r}"
    ov = b.get("material_overrides", {})
    if not isinstance(ov, dict):
        return f"scene key '{where}.material_overrides' must be a table, got {ov!r}"
    for k, v in ov.items():
        if not _is_num(v):
            return (f"scene key '{where}.material_overrides.{k}' must be a number, "
                    f"got {type(v).__name__} {v!r}")
    try:
        mat = get_material((cards or {}).get(b["material"], b["material"]), **ov)
    except ValueError as err:
        return f"scene key '{where}.material': {err}"
    msg = check_material(mat)
    if msg:
        return f"scene key '{where}.material' ({b['material']!r} with overrides): {msg}"
    shape = b.get("shape", "box")
    if shape not in ("box", "gmsh"):
        return f"scene key '{where}.shape' must be 'box' or 'gmsh', got {shape!r}"
    if shape == "box":
        for key in ("lo", "hi"):
            msg = _vec(f"{where}.{key}", b.get(key), dim)
            if msg:
                return msg
        if not all(h > lo for lo, h in zip(b["lo"], b["hi"])):
            return f"scene key '{where}.hi' must exceed '{where}.lo' on every axis, got {b['hi']!r}"
        if ("spacing" in b) == ("particles_across" in b):
            return f"scene body '{where}' needs exactly one of 'spacing' or 'particles_across'"
        if "spacing" in b:
            msg = _num(f"{where}.spacing", b["spacing"], 0.0, lo_open=True)
        else:
            msg = (_int(f"{where}.particles_across", b["particles_across"], 1, 10**6)
                   or _int(f"{where}.across_axis", b.get("across_axis", 1), 0, dim - 1))
        if msg:
            return msg
        lo_, hi_ = np.asarray(b["lo"], float), np.asarray(b["hi"], float)
        dx = (float(b["spacing"]) if "spacing" in b else
              (hi_ - lo_)[b.get("across_axis", 1)] / b["particles_across"])
        thin = [d for d in range(dim) if hi_[d] - lo_[d] < dx * (1 - 1e-9)]
        if thin:
            return (f"scene body '{where}': the spacing {dx:g} m is larger than the body along "
                    f"axis {thin[0]} ({hi_[thin[0]] - lo_[thin[0]]:g} m); every axis needs at "
                    f"least one spacing (check '{where}.lo', '{where}.hi', 'spacing' or "
                    "'particles_across')")
        n = _body_count(b, dim)
        if n > MAX_PARTICLES:
            return (f"scene body '{where}' would have {n:.3g} particles (more than "
                    f"{MAX_PARTICLES:.0e}); raise '{where}.spacing' or lower "
                    f"'{where}.particles_across'")
    else:
        if not isinstance(b.get("geometry"), str) or "mesh_size" not in b:
            return f"scene body '{where}' (shape 'gmsh') needs 'geometry' (a path) and 'mesh_size'"
        msg = _num(f"{where}.mesh_size", b["mesh_size"], 0.0, lo_open=True)
        if msg:
            return msg
    v = b.get("velocity", [0.0] * dim)
    msg = _vec(f"{where}.velocity", v, dim)
    if msg:
        return msg
    speed = math.sqrt(sum(x * x for x in v))
    if speed >= mat.c0:
        return (f"scene key '{where}.velocity': the speed {speed:g} m/s must be below the bulk "
                f"sound speed c0 = {mat.c0:g} m/s of {mat.name!r} (the Mie-Gruneisen fit of "
                "Eq. (3.28) holds only for subsonic impacts)")
    msg = (_num(f"{where}.perturbation", b.get("perturbation", 0.0), 0.0, 0.5)
           or _int(f"{where}.seed", b.get("seed", 0), 0, 2**32 - 1))
    if msg:
        return msg
    if b.get("perturbation", 0.0) >= 0.5:
        return f"scene key '{where}.perturbation' must be in [0, 0.5), got {b['perturbation']!r}"
    return None


def _overlaps(bodies: list[dict[str, Any]], dim: int) -> str | None:
    boxes = [(i, b["lo"], b["hi"]) for i, b in enumerate(bodies) if b.get("shape", "box") == "box"]
    for a in range(len(boxes)):
        for c in range(a + 1, len(boxes)):
            (i, lo1, hi1), (j, lo2, hi2) = boxes[a], boxes[c]
            ov = [min(hi1[d], hi2[d]) - max(lo1[d], lo2[d]) for d in range(dim)]
            if all(o > 1e-12 * max(abs(hi1[d]) + abs(lo1[d]), 1e-300) for d, o in enumerate(ov)):
                return (f"scene keys 'bodies[{i}]' and 'bodies[{j}]': the boxes overlap "
                        f"(by {', '.join(f'{o:.3g}' for o in ov)} m per axis); bodies may touch "
                        "but not overlap")
    return None


def validate_scene(scene: dict[str, Any]) -> str | None:
    """Check keys, types, ranges and units of every key; returns an error message naming the
    offending key and its allowed range, or None. Nothing is built."""
    msg = _unknown("", scene, _TOP)
    if msg:
        return msg
    if scene.get("task", "impact") != "impact":
        return f"scene key 'task' must be 'impact', got {scene.get('task')!r}"
    name = scene.get("name")
    if name is not None and (not isinstance(name, str) or not name or not set(name) <= _NAME_OK
                             or name.startswith(".")):
        return (f"scene key 'name' must be a non-empty string of letters, digits and _ . - + "
                f"(it names output files; no '/'), got {name!r}")
    dim = scene.get("dim", 3)
    if isinstance(dim, bool) or dim not in (2, 3):
        return f"scene key 'dim' must be 2 or 3, got {dim!r}"
    msg = (_num("t_end", scene.get("t_end"), 0.0, lo_open=True)
           or _int("max_steps", scene.get("max_steps", MAX_STEPS), 1, 10**12)
           or _int("threads", scene.get("threads", 1), 1, 4096))
    if msg:
        return msg
    if "dt_max" in scene:
        msg = _num("dt_max", scene["dt_max"], 0.0, lo_open=True, finite=False)
        if msg:
            return msg
    bodies = scene.get("bodies")
    if not isinstance(bodies, list) or not bodies:
        return "scene key 'bodies' must be a non-empty array of tables ([[bodies]])"
    cards = scene_materials(scene)
    if isinstance(cards, str):
        return cards
    names = []
    total = 0.0
    for i, b in enumerate(bodies):
        msg = _validate_body(b, f"bodies[{i}]", dim, cards)
        if msg:
            return msg
        names.append(b.get("name", f"body{i}"))
        total += _body_count(b, dim) if b.get("shape", "box") == "box" else 0.0
    if total > MAX_PARTICLES:
        return (f"scene key 'bodies': the boxes would have {total:.3g} particles in all (more "
                f"than {MAX_PARTICLES:.0e}); raise 'spacing' or lower 'particles_across'")
    if len(set(names)) != len(names):
        return f"scene key 'bodies': body names must be distinct, got {names!r}"
    msg = _overlaps(bodies, dim)
    if msg:
        return msg
    sym = scene.get("symmetry", {})
    msg = _unknown("symmetry", sym, _SYM)
    if msg:
        return msg
    planes = sym.get("planes", [])
    if not isinstance(planes, list):
        return f"scene key 'symmetry.planes' must be a list of [axis, coordinate], got {planes!r}"
    for pl in planes:
        if not (isinstance(pl, list) and len(pl) == 2 and not isinstance(pl[0], bool)
                and pl[0] in range(dim) and _is_num(pl[1]) and math.isfinite(pl[1])):
            return (f"scene key 'symmetry.planes' entries must be [axis in 0..{dim - 1}, "
                    f"finite coordinate], got {pl!r}")
    scheme = scene.get("scheme", {})
    if isinstance(scheme, dict):
        for k, v in scheme.items():
            default = TLSPHScheme._defaults.get(k)
            if isinstance(default, bool) and not isinstance(v, bool):
                return f"scene key 'scheme.{k}': {k} must be true or false, got {v!r}"
            if k in _SCHEME_RANGES:
                lo, hi = _SCHEME_RANGES[k]
                msg = _num(f"scheme.{k}", v, lo, hi, lo_open=k in ("cfl", "contact_stiffness"))
                if msg:
                    return msg
            if k == "kernel" and (not isinstance(v, str) or v not in KERNELS):
                return (f"scene key 'scheme.kernel' must be one of {', '.join(KERNELS)}, "
                        f"got {v!r}")
            if k in ("contact_every", "return_order"):
                msg = _int(f"scheme.{k}", v, 1, 1000)
                if msg:
                    return msg
    for pl in planes:
        ax, c = int(pl[0]), float(pl[1])
        for i, b in enumerate(bodies):
            if b.get("shape", "box") != "box":
                continue
            tol = 1e-9 * (b["hi"][ax] - b["lo"][ax])
            if b["lo"][ax] < c - tol and b["hi"][ax] > c + tol:
                return (f"scene keys 'bodies[{i}].lo'/'hi' and 'symmetry.planes': the body "
                        f"crosses the symmetry plane {pl!r} (axis {ax} from {b['lo'][ax]:g} to "
                        f"{b['hi'][ax]:g}); a body must lie on one side of every plane")
    try:
        TLSPHScheme(**scene.get("scheme", {}))
    except (ValueError, TypeError) as err:
        return f"scene key 'scheme': {err}"
    if scene.get("scheme", {}).get("axisymmetric", False):
        if dim != 2:
            return f"scene key 'scheme.axisymmetric' needs dim = 2 (axes z, r), got dim = {dim!r}"
        if not scene.get("scheme", {}).get("specialised", True):
            return "scene key 'scheme.axisymmetric' needs 'scheme.specialised' = true"
        for pl in planes:
            if pl[0] == 1 and pl[1] != 0.0:
                return ("scene key 'symmetry.planes': in axisymmetry the only plane normal to "
                        f"r (axis 1) is the axis [1, 0.0], got {pl!r}")
        for i, b in enumerate(bodies):
            if b.get("shape", "box") == "box" and "lo" in b and b["lo"][1] < 0.0:
                return (f"scene key 'bodies[{i}].lo' must have r = lo[1] >= 0 in "
                        f"axisymmetry (the axis is r = 0), got {b['lo']!r}")
    pr = scene.get("probes", {})
    msg = _unknown("probes", pr, _PROBES) or _int("probes.every", pr.get("every", 1), 1, 10**9)
    if msg:
        return msg
    if "back_surface" in pr:
        msg = _unknown("probes.back_surface", pr["back_surface"], _BACK)
        if msg:
            return msg
        if pr["back_surface"].get("body") not in names:
            return (f"scene key 'probes.back_surface.body' must name a body "
                    f"({', '.join(names)}), got {pr['back_surface'].get('body')!r}")
        msg = _int("probes.back_surface.axis", pr["back_surface"].get("axis", 0), 0, dim - 1)
        if msg:
            return msg
    gauges = pr.get("gauges", [])
    if not isinstance(gauges, list):
        return f"scene key 'probes.gauges' must be an array of tables, got {gauges!r}"
    for j, g in enumerate(gauges):
        msg = _unknown(f"probes.gauges[{j}]", g, _GAUGE)
        if msg:
            return msg
        if g.get("body") not in names:
            return f"scene key 'probes.gauges[{j}].body' must name a body, got {g.get('body')!r}"
        msg = (_vec(f"probes.gauges[{j}].point", g.get("point"), dim)
               or _int(f"probes.gauges[{j}].axis", g.get("axis", 0), 0, dim - 1))
        if msg:
            return msg
        if not isinstance(g.get("name", "gauge"), str) or not set(g.get("name", "g")) <= _NAME_OK:
            return (f"scene key 'probes.gauges[{j}].name' must be a string of letters, digits "
                    f"and _ . - +, got {g.get('name')!r}")
    out = scene.get("output", {})
    msg = _unknown("output", out, _OUTPUT)
    if msg:
        return msg
    for key, lo in (("vtu_every", 0), ("checkpoint_every", 0), ("check_every", 1)):
        if key in out:
            msg = _int(f"output.{key}", out[key], lo, 10**9)
            if msg:
                return msg + (" (the finiteness guard runs on every step and cannot be switched "
                              "off; check_every is the period of the full per-field check)"
                              if key == "check_every" else "")
    for key in ("png", "progress"):
        if key in out and not isinstance(out[key], bool):
            return f"scene key 'output.{key}' must be true or false, got {out[key]!r}"
    if "dir" in out and (not isinstance(out["dir"], str) or not out["dir"]):
        return f"scene key 'output.dir' must be a non-empty path string, got {out['dir']!r}"
    snaps = out.get("snapshots", [])
    if not isinstance(snaps, list) or not all(_is_num(t) and math.isfinite(t) and t >= 0
                                              for t in snaps):
        return f"scene key 'output.snapshots' must be a list of times >= 0 [s], got {snaps!r}"
    fields = out.get("fields", [])
    if not isinstance(fields, list) or not all(isinstance(f, str) for f in fields):
        return f"scene key 'output.fields' must be a list of field names, got {fields!r}"
    restart = out.get("restart")
    if restart is not None:
        if not isinstance(restart, str) or not os.path.isfile(restart):
            return (f"scene key 'output.restart' must name an existing checkpoint file (.npz), "
                    f"got {restart!r}")
    return None


def _make_body(b: dict[str, Any], i: int, dim: int, cards: dict[str, Material]) -> Body:
    mat = get_material(cards.get(b["material"], b["material"]), **b.get("material_overrides", {}))
    name = b.get("name", f"body{i}")
    vel = b.get("velocity", [0.0] * dim)
    if b.get("shape", "box") == "gmsh":
        return create_gmsh_body(name, mat, b["geometry"], float(b["mesh_size"]), dim, vel)
    lo, hi = np.asarray(b["lo"], float), np.asarray(b["hi"], float)
    if "spacing" in b:
        spacing = float(b["spacing"])
    else:
        ax = int(b.get("across_axis", 1))
        spacing = (hi[ax] - lo[ax]) / int(b["particles_across"])
    return create_box_body(name, mat, lo, hi, spacing, vel, float(b.get("perturbation", 0.0)),
                           int(b.get("seed", 0)))


def _probes(scene: dict[str, Any], sc: TLSPHScheme, names: list[str]) -> ProbeSet:
    st = sc.state
    pr = scene.get("probes", {})
    probes = []
    if "back_surface" in pr:
        bi = names.index(pr["back_surface"]["body"])
        ax = int(pr["back_surface"].get("axis", 0))
        sel = st.body == bi
        dx = sc.bodies[bi].spacing
        xmax = st.X[sel, ax].max()
        idx = np.flatnonzero(sel & (st.X[:, ax] > xmax - 0.5 * dx))
        probes.append(BackSurfaceProbe("back_surface_velocity", idx, ax))
    for g in pr.get("gauges", []):
        bi = names.index(g["body"])
        ax = int(g.get("axis", 0))
        sel = np.flatnonzero(st.body == bi)
        pt = np.zeros(3)
        pt[: st.dim] = g["point"]
        d = np.abs(st.X[sel, ax] - pt[ax])
        layer = sel[d <= d.min() + 0.25 * sc.bodies[bi].spacing]
        # the particles of that layer nearest the point across the section
        rr = np.linalg.norm(st.X[layer] - pt, axis=1)
        idx = layer[rr <= rr.min() + 1.01 * sc.bodies[bi].spacing]
        probes.append(GaugeProbe(f"gauge_{g.get('name', 'gauge')}_stress", idx, ax))
    return ProbeSet(probes)


def _field_maxima(st) -> dict[str, Any]:
    """Maximum of each optional field with the reference position where it occurs."""
    res: dict[str, Any] = {}
    for name in ("eps_p", "omega", "alpha", "T", "D"):
        arr = getattr(st, name)
        if arr.size:
            i = int(np.argmax(arr))
            res[name] = {"max": float(arr[i]), "X": st.X[i, : st.dim].tolist()}
    if st.failed.size and st.failed.any():
        Xf = st.X[st.failed != 0, : st.dim]
        res["failed"] = {"count": int(Xf.shape[0]), "X_min": Xf.min(axis=0).tolist(),
                         "X_max": Xf.max(axis=0).tolist()}
    return res


def run_impact_scene(scene: dict[str, Any], json_path: str | None,
                     scene_path: str | None = None, comm: Any = None) -> dict[str, Any]:
    """Validate and run an impact scene; write JSON (with ``probes``), CSV and PNG.

    Parameters
    ----------
    scene : dict
        The parsed TOML scene (``task = "impact"``).
    json_path : str or None
        Where to write the JSON result (rank 0 only); None writes no JSON.
    scene_path : str, optional
        Path of the TOML file (recorded in the JSON; relative ``output.dir`` and gmsh
        geometries are resolved against it).
    comm : mpi4py communicator, optional
        Errors are raised on all ranks together. The run itself is replicated on every rank
        (the impact module is shared-memory parallel through numba threads); rank 0 writes.

    Returns
    -------
    dict
        The JSON content: ``status``, ``probes`` (histories), ``summary`` (plateaus, arrival
        times), ``energy``, ``performance`` and the output ``files``.

    Raises
    ------
    ValueError
        Unknown scene keys or bad values (the message names the key).
    RuntimeError
        The state went non-finite; the JSON and the last good output are written first, and
        the message names the particles and fields.
    """
    from mpi4py import MPI

    comm = comm if comm is not None else MPI.COMM_WORLD
    raise_collectively(comm, validate_scene(scene))
    rank0 = comm.rank == 0
    dim = int(scene.get("dim", 3))
    name = scene.get("name", os.path.splitext(os.path.basename(scene_path or "impact"))[0])
    base = os.path.dirname(os.path.abspath(scene_path)) if scene_path else os.getcwd()
    out = dict(scene.get("output", {}))
    outdir = out.get("dir", os.path.join("comparisons", "out", "impact", name))
    if json_path and "dir" not in out:
        outdir = os.path.join(os.path.dirname(os.path.abspath(json_path)), f"{name}_out")
    threads = int(scene.get("threads", numba.config.NUMBA_NUM_THREADS if comm.size == 1 else 1))
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))

    bodies_cfg = [dict(b) for b in scene["bodies"]]
    for b in bodies_cfg:
        if b.get("shape") == "gmsh" and not os.path.isabs(b["geometry"]):
            b["geometry"] = os.path.join(base, b["geometry"])
    cards = scene_materials(scene)
    assert isinstance(cards, dict)  # validated above
    bodies = [_make_body(b, i, dim, cards) for i, b in enumerate(bodies_cfg)]
    names = [b.name for b in bodies]
    sc = TLSPHScheme(**scene.get("scheme", {}))
    planes = [(int(a), float(c)) for a, c in scene.get("symmetry", {}).get("planes", [])]
    t_setup = time.perf_counter()
    st = sc.setup(bodies, dim, planes)
    it = LeapfrogIntegrator(sc, dt_max=float(scene.get("dt_max", math.inf)))
    t_setup = time.perf_counter() - t_setup
    probes = _probes(scene, sc, names)
    every = int(scene.get("probes", {}).get("every", 1))
    vtu_every = int(out.get("vtu_every", 0))
    ck_every = int(out.get("checkpoint_every", 0))
    check_every = int(out.get("check_every", 20))  # the full per-field check; the guard is per step
    snapshots = [float(s) for s in out.get("snapshots", [])]
    fields = out.get("fields", ["plastic_strain", "pressure", "damage_volumetric",
                                "temperature", "dissipation_integral"])
    files: dict[str, Any] = {"vtu": [], "png": [], "checkpoints": []}
    if rank0:
        os.makedirs(outdir, exist_ok=True)
    restart = out.get("restart")
    if restart:
        try:
            extra = load_checkpoint(restart, st)
        except (OSError, KeyError, EOFError, ValueError) as err:
            raise ValueError(f"scene key 'output.restart': {restart!r} is not a checkpoint of "
                             f"this scene ({type(err).__name__}: {err})") from None
        sc.pairs.active[:] = extra["active"]
        if not extra["active"].all():
            sc.refresh_pairs()
        sc.n_failed = int(np.count_nonzero(st.failed)) if st.failed.size else 0
        sc.contact.restore({k[8:]: v for k, v in extra.items() if k.startswith("contact_")})
        sc.B[:] = extra["B"]
        sc.dt_loc[:] = extra["dt_loc"]
        sc.contact_energy = float(extra["contact_energy"])
        it.dt = float(extra["dt"])
        for k, v in extra.items():
            if k.startswith("hist_"):
                probes.history[k[5:]] = list(v)
    else:
        probes.record(it)
    t_end = float(scene["t_end"])
    max_steps = int(scene.get("max_steps", MAX_STEPS))
    pvd: list[tuple[float, str]] = []

    def dump_vtu() -> None:
        if rank0 and vtu_every:
            f = f"{name}_{st.step:07d}.vtu"
            write_vtu(os.path.join(outdir, f), st)  # the state passed the guard of this step
            pvd.append((st.t, f))
            write_pvd(os.path.join(outdir, f"{name}.pvd"), pvd)
            files["vtu"].append(os.path.join(outdir, f))

    def snapshot(tag: str) -> None:
        if rank0 and out.get("png", True):
            f = os.path.join(outdir, f"{name}_fields_{tag}.png")
            plot_fields(f, st, fields, title=f"{name}: t = {st.t * 1e6:.3f} us")
            files["png"].append(f)

    status, error = "ok", None
    stopped: BaseException | None = None
    bar = None
    if rank0 and out.get("progress", True):
        try:
            from tqdm import tqdm
            bar = tqdm(total=t_end * 1e6, unit="us", desc=name, leave=False,
                       bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} us [{elapsed}<{remaining}] "
                                  "{postfix}")
        except ImportError:  # pragma: no cover
            bar = None
    t_run = time.perf_counter()
    steps0 = st.step
    snap_i = 0
    while snap_i < len(snapshots) and snapshots[snap_i] <= st.t:
        snap_i += 1
    try:
        it.check_finite()  # the initial (or restarted) state, before any output
        dump_vtu()
        while st.t < t_end * (1 - 1e-12) and st.step < max_steps:
            it.dt = min(it.dt, t_end - st.t) if t_end - st.t > 1e-3 * it.dt else it.dt
            it.step()  # guarded: raises NonFiniteStateError before any search or output
            if st.step % every == 0:
                probes.record(it)
            if st.step % check_every == 0:
                it.check_finite()
            if vtu_every and st.step % vtu_every == 0:
                dump_vtu()
            while snap_i < len(snapshots) and st.t >= snapshots[snap_i]:
                snapshot(f"{snapshots[snap_i] * 1e6:.3f}us")
                snap_i += 1
            if ck_every and st.step % ck_every == 0 and rank0:
                ck = os.path.join(outdir, f"{name}_checkpoint_{st.step:07d}.npz")
                extra = {"active": sc.pairs.active, "B": sc.B, "dt_loc": sc.dt_loc,
                         "dt": it.dt, "contact_energy": sc.contact_energy}
                extra.update({f"contact_{k}": v for k, v in sc.contact.state().items()})
                extra.update({f"hist_{k}": np.asarray(v) for k, v in probes.history.items()})
                save_checkpoint(ck, st, extra)  # temporary file + rename
                files["checkpoints"].append(ck)
            if bar is not None:
                bar.n = st.t * 1e6
                bar.set_postfix_str(f"step {st.step}, dt {it.dt * 1e9:.3f} ns", refresh=False)
                bar.refresh() if st.step % 50 == 0 else None
        it.check_finite()
    except NonFiniteStateError as err:
        status, error = "nonfinite", {"message": str(err), "particles": err.particles[:100].tolist(),
                                      "fields": err.fields}
        logger.error("%s", err)
    except (KeyboardInterrupt, SystemExit, Exception) as err:  # SIGINT/SIGTERM (the CLI's
        # RunStopped) or a failure inside a step: say so in the JSON, then re-raise it as it was
        stopped = err
        status, error = "stopped", {"message": f"the run was stopped at step {st.step} "
                                               f"(t = {st.t:.6g} s): {type(err).__name__}: {err}"}
    if bar is not None:
        bar.close()
    t_run = time.perf_counter() - t_run
    if status == "ok":
        if rank0 and vtu_every and st.step % vtu_every:
            dump_vtu()
        snapshot("final")
    hist = probes.as_arrays()
    summary: dict[str, Any] = {}
    for p in probes.probes:
        summary[p.name] = plateau(hist["t"], hist[p.name])
    E = hist["energy_total"]
    energy = {"initial": float(E[0]), "final": float(E[-1]),
              "max_rel_drift": float(np.max(np.abs(E - E[0])) / abs(E[0])) if E[0] else None}
    nsteps = st.step - steps0
    ended_by = ("t_end" if st.t >= t_end * (1 - 1e-12) else
                "max_steps" if status == "ok" else status)
    result = {
        "task": "impact", "name": name, "scene_path": scene_path, "status": status,
        "error": error, "dim": dim, "n_particles": st.n, "n_pairs": sc.pairs.n_pairs,
        "steps": st.step, "t_final": st.t, "t_end": t_end, "max_steps": max_steps,
        "ended_by": ended_by, "bodies": [repr(b) for b in bodies],
        "materials": [{"body": b.name, **b.material.as_dict()} for b in bodies],
        "scheme": sc.options, "summary": summary, "energy": energy,
        "probes": {k: v.tolist() for k, v in hist.items()},
        "performance": {"setup_s": t_setup, "run_s": t_run, "threads": numba.get_num_threads(),
                        "particle_steps_per_s": st.n * nsteps / t_run if t_run > 0 else None},
        "failed_particles": int(np.count_nonzero(st.failed)) if st.failed.size else None,
        "field_maxima": _field_maxima(st),
        "files": files, "reference": scene.get("reference"),
    }
    if rank0:
        csv = os.path.join(outdir, f"{name}_probes.csv")
        files["csv"] = csv
        png = os.path.join(outdir, f"{name}_probes.png")
        want_png = bool(out.get("png", True) and probes.probes)
        if want_png:
            files["png"].append(png)
        if json_path:  # the record first (strict JSON: a non-finite number becomes null)
            write_json_atomic(json_path, result)
        write_csv(csv, hist)
        if want_png:
            plot_probes(png, hist, [p.name for p in probes.probes], title=name)
    if stopped is not None:
        raise stopped
    raise_collectively(comm, error["message"] if error else None, RuntimeError)
    return result
