"""The one scene loader: a TOML scene read by path or by the name of a shipped scene.

Darcy scenes ship in ``meshless_plugin/problems/scenes``, impact scenes in
``meshless_plugin/impact/scenes``. :func:`resolve_scene` turns a name (``"dirichlet_4_82"``, with or
without ``.toml``) or a path into a file, :func:`read_scene_toml` reads it into a dictionary. Both
raise :class:`SceneFileError` (a ``ValueError``) with a message naming the file, never a raw
traceback; the Darcy and impact validators (``problems/scene.py``, ``impact/scene.py``) take the
dictionary from here.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

__all__ = ["SceneFileError", "shipped_scene_dirs", "shipped_scenes", "resolve_scene", "read_scene_toml"]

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
