"""The one scene loader: a TOML scene read by path or by the name of a shipped scene.

Darcy scenes ship in ``meshless_plugin/problems/scenes``, impact scenes in
``meshless_plugin/impact/scenes``. :func:`resolve_scene` turns a name (``"dirichlet_4_82"``, with or
without ``.toml``) or a path into a file, :func:`read_scene_toml` reads it into a dictionary. Both
raise :class:`SceneFileError` (a ``ValueError``) with a message naming the file, never a raw
traceback; the Darcy and impact validators (``problems/scene.py``, ``impact/scene.py``) take the
dictionary from here.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from pathlib import Path
from typing import Any

__all__ = ["SceneFileError", "shipped_scene_dirs", "shipped_scenes", "resolve_scene", "read_scene_toml", "scene_toml",
           "write_scene_toml"]

_PKG = Path(__file__).resolve().parent.parent


class SceneFileError(ValueError):
    """A scene file that cannot be found, read or parsed (the message names it)."""


def shipped_scene_dirs(kind: str | None = None) -> list[Path]:
    """Folders of the shipped scenes: ``kind = "darcy"``, ``"impact"`` or ``None`` (both, Darcy first).

    Examples
    --------
    >>> [p.parent.name + "/" + p.name for p in shipped_scene_dirs()]
    ['problems/scenes', 'impact/scenes']
    """
    dirs = {"darcy": _PKG / "problems" / "scenes", "impact": _PKG / "impact" / "scenes"}
    if kind is None:
        return list(dirs.values())
    if kind not in dirs:
        raise ValueError(f"kind must be 'darcy', 'impact' or None, got {kind!r}")
    return [dirs[kind]]


def shipped_scenes(kind: str | None = None) -> list[Path]:
    """The shipped scene files (sorted by name within each folder)."""
    return [p for d in shipped_scene_dirs(kind) for p in sorted(d.glob("*.toml"))]


def resolve_scene(name: str | os.PathLike[str], kind: str | None = None) -> Path:
    """The file of a scene given by path or by the name of a shipped scene.

    An existing path wins; otherwise ``name`` (``.toml`` optional) is looked up among the shipped
    scenes of ``kind``. Raises :class:`SceneFileError` naming the file and the shipped names.

    Examples
    --------
    >>> resolve_scene("dirichlet_4_82").name
    'dirichlet_4_82.toml'
    """
    p = Path(name)
    if p.is_file():
        return p
    if p.exists():
        raise SceneFileError(f"scene {str(p)!r} is not a file")
    stem = p.name if p.name.endswith(".toml") else f"{p.name}.toml"
    if p.parent == Path("."):
        for d in shipped_scene_dirs(kind):
            if (d / stem).is_file():
                return d / stem
    names = ", ".join(q.stem for q in shipped_scenes(kind))
    raise SceneFileError(f"scene {str(name)!r}: no such file, and no shipped scene of that name "
                         f"(shipped: {names})")


def read_scene_toml(name: str | os.PathLike[str], kind: str | None = None) -> tuple[dict[str, Any], Path]:
    """``(table, path)`` of a scene given by path or shipped name (see :func:`resolve_scene`)."""
    path = resolve_scene(name, kind)
    try:
        text = path.read_text()
    except OSError as err:
        raise SceneFileError(f"cannot read scene {str(path)!r}: {err.strerror}") from None
    except UnicodeDecodeError:
        raise SceneFileError(f"scene {str(path)!r} is not a text file") from None
    try:
        return tomllib.loads(text), path
    except tomllib.TOMLDecodeError as err:
        raise SceneFileError(f"{path}: not valid TOML: {err}") from None


def _toml_value(v: Any, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(e, where) for e in v) + "]"
    raise ValueError(f"{where}: cannot write {type(v).__name__} {v!r} as TOML")


def scene_toml(table: dict[str, Any]) -> str:
    """The TOML text of a scene table: top-level keys, then one ``[section]`` per sub-table (values:
    booleans, numbers including nan/inf, strings, lists; no deeper tables).

    Examples
    --------
    >>> print(scene_toml({"name": "a", "particles": {"n": [3, 3], "smoothing_factor": 1.2}}), end="")
    name = "a"
    [particles]
    n = [3, 3]
    smoothing_factor = 1.2
    >>> tomllib.loads(scene_toml({"name": "a", "physics": {"permeability": float("inf")}}))["physics"]
    {'permeability': inf}
    """
    lines = [f"{k} = {_toml_value(v, k)}" for k, v in table.items() if not isinstance(v, dict)]
    for sec, sub in table.items():
        if isinstance(sub, dict):
            lines.append(f"[{sec}]")
            for k, v in sub.items():
                if isinstance(v, dict):
                    raise ValueError(f"[{sec}] {k}: nested tables are not scene keys")
                lines.append(f"{k} = {_toml_value(v, f'[{sec}] {k}')}")
    return "\n".join(lines) + "\n"


def write_scene_toml(path: str | os.PathLike[str], table: dict[str, Any]) -> Path:
    """Write a scene table as TOML (:func:`scene_toml`), to a temporary file renamed into place."""
    from .results import atomic_write

    with atomic_write(path) as fh:
        fh.write(scene_toml(table))
    return Path(path)
