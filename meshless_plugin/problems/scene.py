"""Scenes: TOML files that describe one Darcy problem and how to solve it.

A scene is read with :func:`load_scene` and validated against :data:`SCHEMA` before anything is
built: an unknown key or value, a missing field or a wrong type stops with a ``SceneError`` that names
the key (``[method] scheme``), so nothing is computed or written for a wrong scene.

Keys (``*`` = required)::

    name*                      text
    task                       "solve" (default) | "operator" (apply the operator to the exact field)
    [domain]   box*            [[xmin, xmax], [ymin, ymax](, [zmin, zmax])]
    [particles] layout         "grid" (default) | "perturbed" | "cells"
               n*              [nx, ny(, nz)] particles per direction, boundary included ("grid",
                               "perturbed"), or cells per direction ("cells": particles at the cell
                               centres plus one per boundary face)
               perturbation    fraction of the spacing (default 0.1 for "perturbed")
               seed            integer (default 0)
               smoothing_factor  f of h = f h_p (default 1.2), in (0.5, 2]
               boundary_layer  "faces" (default) | "mirror"; layout "cells" only: one particle per
                               boundary face (unknowns with Dirichlet/Neumann rows), or mirrored ghost
                               cells outside the faces, eliminated (one unknown per cell)
               rotation        degrees, 2D, task "operator" only (rotated patch of section 4.4.2:
                               the rotated cloud has no particle on the box's sides to solve with)
    [physics]  permeability    number or numpy expression in x, y, z (default 1); a list (diagonal
                               or full tensor of numbers/expressions); "FILE.npy"; "spe10:KK";
                               "spe10:box:i0:i1:j0:j1:k0:k1" (see problems/permeability.py)
               source          number or expression (default: -div(K grad u) of [exact] if given, else 0)
    [exact]    solution        numpy expression in x, y, z, or "series-4.82" / "series-4.83"
               psi             the four side values of the series [psi_1, psi_2, psi_3, psi_4]
    [boundary] dirichlet       list of sides or "all" (default "all" for task "solve")
               neumann         list of sides
               dirichlet_value number or expression (default: [exact] solution)
               neumann_value   number or expression, the outward flux n.K grad u (default: from [exact])
    [method]   scheme          "m-sph" (default) | "m-sph-harmonic" | "schwaiger" | "brookshaw" |
                               "brookshaw-corrected" | "mmpfa" | "mmpfa-scheme-i" | "mmpfa-scheme-ii" |
                               "mmpfa-divergence" | "tpfa" | "mpfa-o" | "fem-p1" | "fem-p2" | "fem-rt"
                               | "fem-q1" | "fem-q2" (P on triangles/tetrahedra, Q on quadrilaterals/hexahedra)
               diagonal_mean   "harmonic" (4.70a, default) | "arithmetic" (4.70b)   (mmpfa)
               diagonal_part   "consistent" (default) | "thesis"                     (mmpfa)
               kernel          "cubic" (default) | "quintic" | "wendland-c2"
               gradient        "standard" (2.31, default) | "normalized-full" (2.32) |
                               "normalized" (2.33) | "normalized-pair" (2.34)
               gamma_star_fallback  "keep-nt" (default) | "thesis"
               normalization   "trace-inverse" | "inverse-trace" (default per scheme, see operators)
    [solver]   PETSc options without the leading dash (ksp_type, pc_type, ksp_rtol, ...)
    [output]   vtu             path of a VTU file with the particle fields (optional, ends in .vtu)
               png             path of a PNG picture of the solution and error (optional, ends in .png)

Limits checked before anything is built (each refusal names the key and the allowed range): every
number finite; a box coordinate within +-1e15 and each extent at least 1e-9 of the largest coordinate;
particle spacings of the directions within a factor :data:`MAX_SPACING_RATIO` of each other; the
memory the scene needs (:func:`estimate_memory`: particles x neighbours x bytes per pair of the
method) below the machine's physical memory or the caller's ``max_memory``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..io.scenes import SceneFileError, read_scene_toml, shipped_scene_dirs

__all__ = ["SceneError", "Scene", "load_scene", "parse_scene", "scene_dir", "SCHEMA", "SIDES", "estimate_memory",
           "available_memory", "check_output_paths", "SMOOTHING_RANGE", "MAX_SPACING_RATIO"]

#: allowed ``[particles] smoothing_factor``: lower end excluded (at f = 0.5 the support 2 h reaches no
#: neighbour of a lattice), upper end included (the thesis uses 1.001-1.6; the fuzz run found f = 4 on
#: a 7 x 7 grid 4600 times less accurate than f = 1.2, the support then covers the whole box)
SMOOTHING_RANGE = (0.5, 2.0)
#: largest ratio of the particle spacings of two directions (h = f max(spacing): beyond it the short
#: direction gets hundreds of neighbours per row and the error grows, e.g. n = [3, 1000])
MAX_SPACING_RATIO = 4.0

SIDES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
SCHEMES = ("m-sph", "m-sph-harmonic", "schwaiger", "brookshaw", "brookshaw-corrected", "mmpfa",
           "mmpfa-scheme-i", "mmpfa-scheme-ii", "mmpfa-divergence", "tpfa", "mpfa-o", "fem-p1", "fem-p2",
           "fem-rt", "fem-q1", "fem-q2")
MESHLESS_ISOTROPIC = SCHEMES[:5]
MESHLESS_TENSOR = SCHEMES[5:9]
REFERENCE = SCHEMES[9:]
KERNEL_NAMES = ("cubic", "quintic", "wendland-c2")
GRADIENT_NAMES = ("standard", "normalized-full", "normalized", "normalized-pair",
                  "2.31", "2.32", "2.33", "2.34")


class SceneError(ValueError):
    """A scene that is wrong: names the offending key."""


def _num_or_expr(v: Any) -> bool:
    return isinstance(v, (int, float, str)) and not isinstance(v, bool)


def _permeability_spec(v: Any) -> bool:
    if _num_or_expr(v):
        return True
    if isinstance(v, list) and v:
        if all(isinstance(r, list) for r in v):
            return all(all(_num_or_expr(e) for e in r) for r in v)
        return all(_num_or_expr(e) for e in v)
    return False


#: section -> key -> (check, description); ``None`` section key means a top-level key
SCHEMA: dict[str | None, dict[str, tuple[Any, str]]] = {
    None: {"name": (str, "a text"), "task": (("solve", "operator"), "'solve' or 'operator'")},
    "domain": {"box": ("box", "[[xmin, xmax], [ymin, ymax](, [zmin, zmax])]"),
               "gmsh": (str, "a .geo/.msh file (relative to the scene, or a shipped geometry name)"),
               "mesh_size": ("positive", "a positive number (the lc of the shipped .geo files)"),
               "dim": (int, "2 or 3")},
    "particles": {
        "layout": (("grid", "perturbed", "cells", "vertices"), "'grid', 'perturbed', 'cells' or 'vertices' (gmsh)"),
        "n": ("intlist", "a list of integers >= 2, one per direction"),
        "perturbation": ("fraction", "a number in [0, 0.5)"),
        "seed": (int, "an integer"),
        "smoothing_factor": ("smoothing", f"a number in ({SMOOTHING_RANGE[0]}, {SMOOTHING_RANGE[1]}]"),
        "rotation": ("number", "a number (degrees)"),
        "boundary_layer": (("faces", "mirror"), "'faces' or 'mirror' (layout 'cells')"),
    },
    "physics": {"permeability": (_permeability_spec, "a number, an expression in x, y, z, a list "
                                 "(diagonal or full tensor of numbers/expressions), 'FILE.npy', 'spe10:KK' "
                                 "or 'spe10:box:i0:i1:j0:j1:k0:k1'"),
                "source": (_num_or_expr, "a number or an expression in x, y, z")},
    "exact": {"solution": (str, "an expression in x, y, z or 'series-4.82' / 'series-4.83'"),
              "psi": ("numlist4", "four numbers [psi_1, psi_2, psi_3, psi_4]")},
    "boundary": {"dirichlet": ("sides", "a list of sides (xmin ... zmax) or 'all'"),
                 "neumann": ("sides", "a list of sides (xmin ... zmax) or 'all'"),
                 "dirichlet_value": (_num_or_expr, "a number or an expression"),
                 "neumann_value": (_num_or_expr, "a number or an expression")},
    "method": {"scheme": (SCHEMES, " | ".join(SCHEMES)), "kernel": (KERNEL_NAMES, " | ".join(KERNEL_NAMES)),
               "gradient": (GRADIENT_NAMES, " | ".join(GRADIENT_NAMES[:4])),
               "gamma_star_fallback": (("keep-nt", "thesis"), "'keep-nt' or 'thesis'"),
               "normalization": (("trace-inverse", "inverse-trace"), "'trace-inverse' or 'inverse-trace'"),
               "diagonal_mean": (("harmonic", "arithmetic"), "'harmonic' (4.70a) or 'arithmetic' (4.70b)"),
               "diagonal_part": (("consistent", "thesis"), "'consistent' or 'thesis'")},
    "solver": {},  # free PETSc options, checked against PETSc before assembly (operators.check_petsc_options)
    "output": {"vtu": (lambda v: isinstance(v, str) and v.endswith(".vtu"), "a file path ending in .vtu"),
               "png": (lambda v: isinstance(v, str) and v.endswith(".png"), "a file path ending in .png")},
}


def _check(section: str | None, key: str, value: Any) -> None:
    where = f"[{section}] {key}" if section else key
    check, desc = SCHEMA[section][key]
    ok = True
    if isinstance(check, tuple):
        ok = isinstance(value, str) and value in check
    elif check is str:
        ok = isinstance(value, str)
    elif check is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif callable(check) and not isinstance(check, str):
        ok = bool(check(value))
    elif check == "number":
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    elif check == "positive":
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    elif check == "smoothing":
        ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
              and SMOOTHING_RANGE[0] < value <= SMOOTHING_RANGE[1])
    elif check == "fraction":
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and 0 <= value < 0.5
    elif check == "intlist":
        ok = isinstance(value, list) and 1 <= len(value) <= 3 and all(
            isinstance(v, int) and not isinstance(v, bool) and v >= 2 for v in value)
    elif check == "numlist4":
        ok = isinstance(value, list) and len(value) == 4 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    elif check == "sides":
        ok = value == "all" or (isinstance(value, list) and all(v in SIDES for v in value))
    elif check == "box":
        ok = (isinstance(value, list) and 1 <= len(value) <= 3 and all(
            isinstance(r, list) and len(r) == 2 and all(isinstance(v, (int, float)) for v in r)
            and r[1] > r[0] for r in value))
    if not ok:
        raise SceneError(f"{where} = {value!r} is not valid: expected {desc}")


def _non_finite(value: Any, where: str) -> str | None:
    """The key of the first non-finite number inside a scene value (``where`` names ``value``'s key:
    ``""`` for the whole scene, ``"[physics]"`` for a section), else ``None``."""
    if isinstance(value, float) and not math.isfinite(value):
        return where
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for k, v in items:
        if isinstance(value, list):
            w = f"{where}[{k}]"
        elif where == "":
            w = f"[{k}]" if isinstance(v, dict) else str(k)
        else:
            w = f"{where} {k}" if where.startswith("[") and where.endswith("]") and " " not in where else f"{where}.{k}"
        bad = _non_finite(v, w)
        if bad:
            return bad
    return None


def _check_box(box: list[list[float]]) -> None:
    big = max(max(abs(v) for v in r) for r in box)
    if big > 1e15:
        raise SceneError(f"[domain] box = {box!r}: coordinates must lie within +-1e15")
    for a, (lo, hi) in enumerate(box):
        if hi - lo < 1e-9 * max(big, 1e-300):
            raise SceneError(f"[domain] box = {box!r}: direction {a} has extent {hi - lo:g}, less than 1e-9 "
                             "of the largest coordinate (the particles would coincide in floating point)")


def _check_tensor_shape(perm: Any, dim: int) -> None:
    if not isinstance(perm, list):
        return
    if all(isinstance(r, list) for r in perm):
        if len(perm) != dim or any(len(r) != dim for r in perm):
            raise SceneError(f"[physics] permeability = {perm!r}: a full tensor needs {dim} rows of {dim} entries "
                             f"for a {dim}D box")
    elif len(perm) != dim or any(isinstance(r, list) for r in perm):
        raise SceneError(f"[physics] permeability = {perm!r}: a diagonal tensor needs {dim} entries for a {dim}D box")


def _spacings(box: list[list[float]], n: list[int], layout: str) -> list[float]:
    return [(hi - lo) / (k if layout == "cells" else k - 1) for (lo, hi), k in zip(box, n)]


#: bytes of memory per matrix entry (particle pair): neighbour lists and kernel terms while assembling,
#: the CSR arrays and PETSc's copy of them, GMRES + BoomerAMG. Measured peak RSS over the import's
#: (``.w2e``-style runs of ``run_scene``: m-sph 168-219 B, mmpfa/Scheme III 303-441 B, TPFA 704 B per
#: entry), rounded up by about 1.5-2 so that the estimate errs on the safe side
BYTES_PER_PAIR = {"isotropic": 400.0, "tensor": 700.0, "reference": 1200.0}
#: fixed cost of a run (Python, PETSc, numba, dolfinx: ~165 MB measured after the imports) in bytes
BASE_BYTES = 300e6


def estimate_memory(scene: "Scene") -> dict[str, float]:
    """Memory a box scene needs, from its particle count, neighbours per particle and method.

    ``particles`` is ``prod(n)`` (plus one particle per boundary face for ``layout = "cells"``); the
    neighbours of a particle are those inside the kernel support ``s h = s f max(spacing)``, about
    ``c_d (s f max(spacing))^d / prod(spacing)`` with ``c_2 = pi``, ``c_3 = 4 pi / 3`` (the tensor
    schemes have as many matrix entries, with more work space per entry); the reference methods
    (TPFA, MPFA-O, FEM) have 9 (2D) or 27 (3D) entries per row at most. Returns ``{"particles", "neighbours",
    "bytes"}``. A gmsh scene returns ``bytes = 0`` (its size is known only once it is meshed).
    """
    from ..kernels import get_kernel

    if scene.is_gmsh:
        return {"particles": 0.0, "neighbours": 0.0, "bytes": 0.0}
    p = scene.particles
    box, n, dim = scene.domain["box"], [int(k) for k in p["n"]], scene.dim
    npart = float(math.prod(n))
    if p["layout"] == "cells":
        npart += 2.0 * sum(math.prod(n) / k for k in n)
    sp = _spacings(box, n, p["layout"])
    scheme = scene.method["scheme"]
    if scheme in REFERENCE:
        kind, nb = "reference", {2: 9.0, 3: 27.0}.get(dim, 3.0) * (6.0 if scheme == "fem-p2" else 1.0)
    else:
        try:
            s = get_kernel(scene.method["kernel"]).support
        except (KeyError, ValueError):
            s = 3.0
        r = s * float(p["smoothing_factor"]) * max(sp)
        c = {1: 2.0, 2: math.pi, 3: 4.0 * math.pi / 3.0}[dim]
        nb = max(1.0, c * r ** dim / math.prod(sp))
        kind = "tensor" if scheme in MESHLESS_TENSOR else "isotropic"
    nb = min(nb, npart)
    return {"particles": npart, "neighbours": nb, "bytes": BASE_BYTES + npart * (nb + 1.0) * BYTES_PER_PAIR[kind]}


def available_memory() -> float:
    """Bytes of memory of this machine: its physical memory (``MemTotal`` of /proc/meminfo, else
    ``sysconf``, else infinity). The machine's size, not what other processes leave free at the moment,
    so that the same scene is accepted or refused the same way every time; ``--max-memory`` sets a
    tighter bound."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemTotal:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        import os

        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def _check_memory(scene: "Scene", max_memory: float | None) -> None:
    est = estimate_memory(scene)
    limit = available_memory() if max_memory is None else float(max_memory)
    if est["bytes"] > limit:
        raise SceneError(
            f"[particles] n = {list(scene.particles['n'])}, smoothing_factor = {scene.particles['smoothing_factor']}"
            f": the scene needs about {est['bytes'] / 2**30:.3g} GiB ({est['particles']:.3g} particles x "
            f"{est['neighbours']:.3g} neighbours, scheme {scene.method['scheme']}), more than the "
            f"{limit / 2**30:.3g} GiB {'of this machine' if max_memory is None else 'allowed (--max-memory)'}: "
            "reduce n or smoothing_factor, or raise the limit with --max-memory")


def check_output_paths(paths: dict[str, str]) -> str | None:
    """A message naming the first output (``{"[output] vtu": path, ...}``) that cannot be written,
    else ``None``: the name must fit the file system's limits, its folder must be a folder (or be
    creatable) and writable. Checked before the run, so that a long solve does not end in a write
    error; call it on every rank and pass the result to ``raise_collectively``."""
    import os

    for key, path in paths.items():
        if not path:
            continue
        p = Path(path)
        where = f"{key} = {str(path)!r}"
        try:
            name_max = os.pathconf(p.parent if p.parent.exists() else ".", "PC_NAME_MAX")
            path_max = os.pathconf(".", "PC_PATH_MAX")
        except (OSError, ValueError):
            name_max, path_max = 255, 4096
        if len(p.name.encode()) + 16 > name_max:  # + the temporary file's prefix and suffix
            return f"{where}: the file name is longer than {name_max - 16} bytes"
        if len(str(p.resolve()).encode()) + 16 > path_max:
            return f"{where}: the path is longer than {path_max - 16} bytes"
        if p.is_dir():
            return f"{where}: is a folder, expected a file path"
        folder = p.parent
        while not folder.exists():
            folder = folder.parent
        if not folder.is_dir():
            return f"{where}: {str(folder)!r} is a file, not a folder"
        if not os.access(folder, os.W_OK | os.X_OK):
            return f"{where}: the folder {str(folder)!r} is not writable"
    return None


@dataclass
class Scene:
    """A validated scene (the TOML tables as dictionaries, with defaults filled in)."""

    name: str
    task: str
    domain: dict[str, Any]
    particles: dict[str, Any]
    physics: dict[str, Any]
    exact: dict[str, Any]
    boundary: dict[str, Any]
    method: dict[str, Any]
    solver: dict[str, Any]
    output: dict[str, Any]
    path: str | None = None
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def dim(self) -> int:
        if "gmsh" in self.domain:
            return int(self.domain.get("dim", 2))
        return len(self.domain["box"])

    @property
    def is_gmsh(self) -> bool:
        return "gmsh" in self.domain


def parse_scene(data: dict[str, Any], path: str | None = None, max_memory: float | None = None) -> Scene:
    """Validate a scene dictionary (as read from TOML) and fill in the defaults.

    ``max_memory`` (bytes) bounds :func:`estimate_memory`; ``None``: the machine's physical memory,
    ``math.inf``: no bound.
    """
    if not isinstance(data, dict):
        raise SceneError("a scene must be a TOML table")
    bad = _non_finite(data, "")
    if bad:
        raise SceneError(f"{bad}: a number must be finite (not nan or inf)")
    scene = _parse_scene(data, path)
    if not scene.is_gmsh:
        _check_memory(scene, max_memory)
    return scene


def _parse_scene(data: dict[str, Any], path: str | None) -> Scene:
    for key, value in data.items():
        if key in SCHEMA and key is not None:
            if not isinstance(value, dict):
                raise SceneError(f"[{key}] must be a table, got {value!r}")
            if key == "solver":
                for k, v in value.items():
                    if not isinstance(v, (str, int, float, bool)):
                        raise SceneError(f"[solver] {k} = {v!r}: PETSc options take a number, text or true/false")
                continue
            for k, v in value.items():
                if k not in SCHEMA[key]:
                    raise SceneError(f"unknown key [{key}] {k}: allowed keys are {', '.join(SCHEMA[key])}")
                _check(key, k, v)
        elif key in SCHEMA[None]:
            _check(None, key, value)
        else:
            allowed = list(SCHEMA[None]) + [f"[{s}]" for s in SCHEMA if s]
            raise SceneError(f"unknown key {key!r}: allowed are {', '.join(allowed)}")
    if "name" not in data:
        raise SceneError("missing key name")
    dom = data.get("domain", {})
    if "box" not in dom and "gmsh" not in dom:
        raise SceneError("missing key [domain] box (or [domain] gmsh)")
    if "box" in dom and "gmsh" in dom:
        raise SceneError("[domain] give either box or gmsh, not both")
    if "gmsh" in dom:
        return _parse_gmsh_scene(data, path)
    if "mesh_size" in dom or "dim" in dom:
        raise SceneError("[domain] mesh_size and dim go with [domain] gmsh")
    if "particles" not in data or "n" not in data["particles"]:
        raise SceneError("missing key [particles] n")
    if data["particles"].get("layout") == "vertices":
        raise SceneError("[particles] layout = 'vertices' needs a [domain] gmsh mesh")
    dim = len(data["domain"]["box"])
    if len(data["particles"]["n"]) != dim:
        raise SceneError(f"[particles] n has {len(data['particles']['n'])} entries but [domain] box "
                         f"has {dim} directions")
    _check_box(data["domain"]["box"])
    _check_tensor_shape(data.get("physics", {}).get("permeability"), dim)
    task = data.get("task", "solve")
    particles = {"layout": "grid", "seed": 0, "smoothing_factor": 1.2, "rotation": 0.0,
                 **data.get("particles", {})}
    if particles["layout"] == "cells" and any(k < 1 for k in particles["n"]):
        raise SceneError("[particles] n: cells per direction must be >= 1")
    if particles["layout"] in ("grid", "perturbed") and min(particles["n"]) < 3:
        raise SceneError(f"[particles] n = {list(particles['n'])}: layout {particles['layout']!r} needs at least 3 "
                         "particles per direction (with 2 every particle is on the boundary: no unknown is left)")
    sp = _spacings(data["domain"]["box"], particles["n"], particles["layout"])
    if max(sp) > MAX_SPACING_RATIO * min(sp):
        raise SceneError(f"[particles] n = {list(particles['n'])} on [domain] box = {data['domain']['box']!r}: "
                         f"the particle spacings {', '.join(f'{v:.3g}' for v in sp)} differ by more than a "
                         f"factor {MAX_SPACING_RATIO:g} (h = f max(spacing) would give the short direction "
                         "too many neighbours); choose n in proportion to the box")
    if "boundary_layer" in particles and particles["layout"] != "cells":
        raise SceneError(f"[particles] boundary_layer applies to layout = 'cells', not {particles['layout']!r}")
    particles.setdefault("boundary_layer", "faces")
    if particles["boundary_layer"] == "mirror" and task != "solve":
        raise SceneError("[particles] boundary_layer = 'mirror' needs task = 'solve' (the ghosts are eliminated "
                         "from the solved system)")
    particles.setdefault("perturbation", 0.1 if particles["layout"] == "perturbed" else 0.0)
    if particles["layout"] == "grid" and particles["perturbation"]:
        raise SceneError("[particles] perturbation is set but layout = 'grid': use layout = 'perturbed'")
    if particles["rotation"] and dim != 2:
        raise SceneError("[particles] rotation is only supported in 2D")
    if particles["rotation"] and task != "operator":
        raise SceneError(f"[particles] rotation = {particles['rotation']!r} needs task = 'operator' (the rotated "
                         "patch of section 4.4.2); a rotated cloud has no particles on the box's sides for the "
                         "boundary conditions of task = 'solve'")
    exact = dict(data.get("exact", {}))
    boundary = dict(data.get("boundary", {}))
    if task == "solve":
        boundary.setdefault("dirichlet", [] if boundary.get("neumann") else "all")
    for k in ("dirichlet", "neumann"):
        if boundary.get(k) == "all":
            boundary[k] = list(SIDES[: 2 * dim])
        boundary.setdefault(k, [])
        bad = [s for s in boundary[k] if SIDES.index(s) >= 2 * dim]
        if bad:
            raise SceneError(f"[boundary] {k} names side(s) {', '.join(bad)} that a {dim}D box does not have")
    if task == "solve" and not boundary["dirichlet"] and not boundary["neumann"]:
        raise SceneError("[boundary] a 'solve' scene needs dirichlet and/or neumann sides")
    if task == "solve" and not boundary["dirichlet"]:
        raise SceneError("[boundary] dirichlet: a pure Neumann problem is singular; give at least one Dirichlet side")
    free = [side for side in SIDES[: 2 * dim] if side not in boundary["dirichlet"] and side not in boundary["neumann"]]
    if task == "solve" and free:
        raise SceneError(f"[boundary] side(s) {', '.join(free)} have no condition: list every side of the box under "
                         "dirichlet or neumann (a meshless row at a boundary particle is no boundary condition: the "
                         "answer would be wrong)")
    if task == "operator" and "solution" not in exact:
        raise SceneError("missing key [exact] solution: task = 'operator' applies the operator to it")
    if boundary["dirichlet"] and "dirichlet_value" not in boundary and "solution" not in exact:
        raise SceneError("[boundary] dirichlet_value is missing and there is no [exact] solution to take it from")
    if boundary["neumann"] and "neumann_value" not in boundary and "solution" not in exact:
        raise SceneError("[boundary] neumann_value is missing and there is no [exact] solution to take it from")
    if str(exact.get("solution", "")).startswith("series-"):
        if exact["solution"] not in ("series-4.82", "series-4.83"):
            raise SceneError(f"[exact] solution = {exact['solution']!r}: known series are series-4.82, series-4.83")
        if dim != 2:
            raise SceneError("[exact] the series solutions (4.82), (4.83) are 2D")
        if "permeability" in data.get("physics", {}) and data["physics"]["permeability"] not in (1, 1.0):
            raise SceneError("[physics] permeability must be 1 with the series solutions (4.82)/(4.83)")
    elif "psi" in exact:
        raise SceneError("[exact] psi is only used with solution = 'series-4.82' or 'series-4.83'")
    method = {"scheme": "m-sph", "kernel": "cubic", "gradient": "standard",
              "gamma_star_fallback": "keep-nt", "normalization": None, "diagonal_mean": "harmonic",
              "diagonal_part": "consistent", **data.get("method", {})}
    solver = dict(data.get("solver", {}))
    return Scene(name=data["name"], task=task, domain=dict(data["domain"]), particles=particles,
                 physics={"permeability": 1.0, **data.get("physics", {})}, exact=exact,
                 boundary=boundary, method=method, solver=solver, output=dict(data.get("output", {})),
                 path=path, raw=data)


def _parse_gmsh_scene(data: dict[str, Any], path: str | None) -> Scene:
    """A scene on a gmsh domain: particles at the mesh vertices, Dirichlet on all its boundary."""
    dom = dict(data["domain"])
    dim = int(dom.get("dim", 2))
    if dim not in (2, 3):
        raise SceneError(f"[domain] dim = {dim}: expected 2 or 3")
    particles = {"layout": "vertices", "smoothing_factor": 1.5, "seed": 0, "rotation": 0.0, "perturbation": 0.0,
                 **data.get("particles", {})}
    if particles["layout"] != "vertices":
        raise SceneError("[particles] layout: a gmsh domain puts the particles at the mesh vertices ('vertices')")
    for k in ("n", "perturbation", "rotation", "boundary_layer"):
        if k in data.get("particles", {}):
            raise SceneError(f"[particles] {k} does not apply to a gmsh domain (the mesh gives the particles)")
    task = data.get("task", "solve")
    boundary = {"dirichlet": "all", "neumann": [], **data.get("boundary", {})}
    if boundary["dirichlet"] != "all" or boundary.get("neumann"):
        raise SceneError("[boundary] on a gmsh domain only dirichlet = 'all' is supported so far")
    exact = dict(data.get("exact", {}))
    if str(exact.get("solution", "")).startswith("series-"):
        raise SceneError("[exact] the series solutions need a box")
    if "dirichlet_value" not in boundary and "solution" not in exact:
        raise SceneError("[boundary] dirichlet_value is missing and there is no [exact] solution to take it from")
    method = {"scheme": "m-sph", "kernel": "cubic", "gradient": "standard", "gamma_star_fallback": "keep-nt",
              "normalization": None, "diagonal_mean": "harmonic", "diagonal_part": "consistent",
              **data.get("method", {})}
    return Scene(name=data["name"], task=task, domain=dom, particles=particles,
                 physics={"permeability": 1.0, **data.get("physics", {})}, exact=exact, boundary=boundary,
                 method=method, solver=dict(data.get("solver", {})), output=dict(data.get("output", {})),
                 path=path, raw=data)


def gmsh_path(scene: Scene) -> Path:
    """The scene's gmsh file: relative to the scene file, else a shipped geometry."""
    name = scene.domain["gmsh"]
    base = Path(scene.path).parent if scene.path else Path.cwd()
    for cand in (base / name, Path(name)):
        if cand.is_file():
            return cand
    shipped = Path(__file__).resolve().parent.parent / "data" / "geometry" / name
    if shipped.is_file():
        return shipped
    raise SceneError(f"[domain] gmsh = {name!r}: no such file next to the scene or among the shipped geometries")


def scene_dir() -> Path:
    """Folder of the Darcy scenes shipped with the package (``meshless_plugin/problems/scenes``)."""
    return shipped_scene_dirs("darcy")[0]


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file, given by path or by the name of a shipped scene."""
    try:
        data, p = read_scene_toml(path, "darcy")
    except SceneFileError as err:
        raise SceneError(str(err)) from None
    return parse_scene(data, str(p))
