"""TOML scenes of the impact module and their runner, :func:`run_impact_scene`.

A scene (``task = "impact"``) names the bodies (boxes or gmsh geometries, a material card, an
initial velocity), the symmetry planes, the scheme options (only the physics it enables --
``damage``, ``heating``, ``fracture`` -- is allocated and run), the probes and the output.
See ``meshless_plugin/impact/scenes/*.toml`` and ``docs/impact.md``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from typing import Any

import numba
import numpy as np

from .._parallel import raise_collectively
from ..io.scenes import read_scene_toml
from .bodies import Body, create_box_body, create_gmsh_body
from .integrator import LeapfrogIntegrator, NonFiniteStateError
from .materials import get_material
from .output import (load_checkpoint, plot_fields, plot_probes, save_checkpoint, write_csv,
                     write_pvd, write_vtu)
from .probes import BackSurfaceProbe, GaugeProbe, ProbeSet, plateau
from .scheme import TLSPHScheme

__all__ = ["run_impact_scene", "load_scene", "validate_scene", "SCENE_DIR"]

logger = logging.getLogger(__name__)

SCENE_DIR = os.path.join(os.path.dirname(__file__), "scenes")

_TOP = {"task", "name", "description", "dim", "t_end", "max_steps", "dt_max", "scheme", "bodies",
        "symmetry", "probes", "output", "threads", "reference"}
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


def validate_scene(scene: dict[str, Any]) -> str | None:
    """Check keys and values; returns an error message naming the offending key, or None."""
    msg = _unknown("", scene, _TOP)
    if msg:
        return msg
    if scene.get("task", "impact") != "impact":
        return f"scene key 'task' must be 'impact', got {scene.get('task')!r}"
    dim = scene.get("dim", 3)
    if dim not in (2, 3):
        return f"scene key 'dim' must be 2 or 3, got {dim!r}"
    t_end = scene.get("t_end")
    if not isinstance(t_end, (int, float)) or not t_end > 0:
        return f"scene key 't_end' must be a positive number, got {t_end!r}"
    bodies = scene.get("bodies")
    if not isinstance(bodies, list) or not bodies:
        return "scene key 'bodies' must be a non-empty array of tables ([[bodies]])"
    names = []
    for i, b in enumerate(bodies):
        where = f"bodies[{i}]"
        msg = _unknown(where, b, _BODY)
        if msg:
            return msg
        names.append(b.get("name", f"body{i}"))
        try:
            get_material(b.get("material", ""), **b.get("material_overrides", {}))
        except ValueError as err:
            return f"scene key '{where}.material': {err}"
        shape = b.get("shape", "box")
        if shape not in ("box", "gmsh"):
            return f"scene key '{where}.shape' must be 'box' or 'gmsh', got {shape!r}"
        if shape == "box":
            for key in ("lo", "hi"):
                v = b.get(key)
                if not isinstance(v, list) or len(v) != dim:
                    return f"scene key '{where}.{key}' must be a list of {dim} numbers, got {v!r}"
            if ("spacing" in b) == ("particles_across" in b):
                return f"scene body '{where}' needs exactly one of 'spacing' or 'particles_across'"
        elif "geometry" not in b or "mesh_size" not in b:
            return f"scene body '{where}' (shape 'gmsh') needs 'geometry' and 'mesh_size'"
        v = b.get("velocity", [0.0] * dim)
        if not isinstance(v, list) or len(v) != dim:
            return f"scene key '{where}.velocity' must be a list of {dim} numbers, got {v!r}"
        pert = b.get("perturbation", 0.0)
        if not 0.0 <= pert < 0.5:
            return f"scene key '{where}.perturbation' must be in [0, 0.5), got {pert!r}"
    sym = scene.get("symmetry", {})
    msg = _unknown("symmetry", sym, _SYM)
    if msg:
        return msg
    for pl in sym.get("planes", []):
        if not (isinstance(pl, list) and len(pl) == 2 and pl[0] in range(dim)):
            return f"scene key 'symmetry.planes' entries must be [axis, coordinate], got {pl!r}"
    try:
        TLSPHScheme(**scene.get("scheme", {}))
    except ValueError as err:
        return f"scene key 'scheme': {err}"
    if scene.get("scheme", {}).get("axisymmetric", False):
        if dim != 2:
            return f"scene key 'scheme.axisymmetric' needs dim = 2 (axes z, r), got dim = {dim!r}"
        if not scene.get("scheme", {}).get("specialised", True):
            return "scene key 'scheme.axisymmetric' needs 'scheme.specialised' = true"
        for pl in sym.get("planes", []):
            if pl[0] == 1 and pl[1] != 0.0:
                return ("scene key 'symmetry.planes': in axisymmetry the only plane normal to "
                        f"r (axis 1) is the axis [1, 0.0], got {pl!r}")
        for i, b in enumerate(scene.get("bodies", [])):
            if b.get("shape", "box") == "box" and "lo" in b and b["lo"][1] < 0.0:
                return (f"scene key 'bodies[{i}].lo' must have r = lo[1] >= 0 in "
                        f"axisymmetry (the axis is r = 0), got {b['lo']!r}")
    pr = scene.get("probes", {})
    msg = _unknown("probes", pr, _PROBES)
    if msg:
        return msg
    if "back_surface" in pr:
        msg = _unknown("probes.back_surface", pr["back_surface"], _BACK)
        if msg:
            return msg
        if pr["back_surface"].get("body") not in names:
            return (f"scene key 'probes.back_surface.body' must name a body "
                    f"({', '.join(names)}), got {pr['back_surface'].get('body')!r}")
    for j, g in enumerate(pr.get("gauges", [])):
        msg = _unknown(f"probes.gauges[{j}]", g, _GAUGE)
        if msg:
            return msg
        if g.get("body") not in names:
            return f"scene key 'probes.gauges[{j}].body' must name a body, got {g.get('body')!r}"
        if not isinstance(g.get("point"), list) or len(g["point"]) != dim:
            return f"scene key 'probes.gauges[{j}].point' must be a list of {dim} numbers"
    out = scene.get("output", {})
    msg = _unknown("output", out, _OUTPUT)
    if msg:
        return msg
    return None


def _make_body(b: dict[str, Any], i: int, dim: int) -> Body:
    mat = get_material(b["material"], **b.get("material_overrides", {}))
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
    bodies = [_make_body(b, i, dim) for i, b in enumerate(bodies_cfg)]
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
    check_every = int(out.get("check_every", 20))
    snapshots = [float(s) for s in out.get("snapshots", [])]
    fields = out.get("fields", ["plastic_strain", "pressure", "damage_volumetric",
                                "temperature", "dissipation_integral"])
    files: dict[str, Any] = {"vtu": [], "png": [], "checkpoints": []}
    if rank0:
        os.makedirs(outdir, exist_ok=True)
    restart = out.get("restart")
    if restart:
        extra = load_checkpoint(restart, st)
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
    max_steps = int(scene.get("max_steps", 10**9))
    pvd: list[tuple[float, str]] = []

    def dump_vtu() -> None:
        if rank0 and vtu_every:
            f = f"{name}_{st.step:07d}.vtu"
            write_vtu(os.path.join(outdir, f), st)
            pvd.append((st.t, f))
            write_pvd(os.path.join(outdir, f"{name}.pvd"), pvd)
            files["vtu"].append(os.path.join(outdir, f))

    def snapshot(tag: str) -> None:
        if rank0 and out.get("png", True):
            f = os.path.join(outdir, f"{name}_fields_{tag}.png")
            plot_fields(f, st, fields, title=f"{name}: t = {st.t * 1e6:.3f} us")
            files["png"].append(f)

    status, error = "ok", None
    bar = None
    if rank0 and out.get("progress", True):
        try:
            from tqdm import tqdm
            bar = tqdm(total=t_end * 1e6, unit="us", desc=name, leave=False,
                       bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} us [{elapsed}<{remaining}] "
                                  "{postfix}")
        except ImportError:  # pragma: no cover
            bar = None
    dump_vtu()
    t_run = time.perf_counter()
    steps0 = st.step
    snap_i = 0
    while snap_i < len(snapshots) and snapshots[snap_i] <= st.t:
        snap_i += 1
    try:
        while st.t < t_end * (1 - 1e-12) and st.step < max_steps:
            it.dt = min(it.dt, t_end - st.t) if t_end - st.t > 1e-3 * it.dt else it.dt
            it.step()
            if st.step % every == 0:
                probes.record(it)
            if check_every and st.step % check_every == 0:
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
                save_checkpoint(ck, st, extra)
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
    result = {
        "task": "impact", "name": name, "scene_path": scene_path, "status": status,
        "error": error, "dim": dim, "n_particles": st.n, "n_pairs": sc.pairs.n_pairs,
        "steps": st.step, "t_final": st.t, "bodies": [repr(b) for b in bodies],
        "materials": {m.name: m.as_dict() for m in sc.materials},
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
        write_csv(csv, hist)
        files["csv"] = csv
        if out.get("png", True) and probes.probes:
            png = os.path.join(outdir, f"{name}_probes.png")
            plot_probes(png, hist, [p.name for p in probes.probes], title=name)
            files["png"].append(png)
        if json_path:
            os.makedirs(os.path.dirname(os.path.abspath(json_path)), exist_ok=True)
            with open(json_path, "w") as f:
                json.dump(result, f, indent=1, default=float)
    raise_collectively(comm, error["message"] if error else None, RuntimeError)
    return result
