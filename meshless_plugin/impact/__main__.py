"""python -m meshless_plugin.impact SCENE [--json OUT] [--set key=value ...]

A stand-alone runner for impact scenes (the package command line, python -m meshless_plugin run, routes
task = "impact" scenes to the same run_impact_scene). --set overrides scene keys with dotted paths,
e.g. --set t_end=1e-6 or --set bodies.0.velocity=[2000.0,0,0] (values are parsed as TOML).

Exit codes: 0 ok; 2 bad scene, bad --set or missing file (the message names it); 3 the run failed
(non-finite state; the JSON says so).
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from typing import Any

from ..io import clean_record
from ..io.scenes import resolve_scene
from .scene import load_scene, run_impact_scene

__all__ = ["main", "apply_override", "build_parser"]


def apply_override(scene: dict[str, Any], assignment: str) -> None:
    """Apply one ``dotted.key=value`` override (value parsed as a TOML value); ``ValueError`` names it."""
    key, eq, raw = assignment.partition("=")
    if not eq or not key:
        raise ValueError(f"--set needs key=value, got {assignment!r}")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"--set {key}: {raw!r} is not a TOML value ({err})") from None
    parts = key.split(".")
    node: Any = scene
    try:
        for p in parts[:-1]:
            node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
        last = parts[-1]
        if isinstance(node, list):
            node[int(last)] = value
        elif isinstance(node, dict):
            node[last] = value
        else:
            raise TypeError
    except (ValueError, IndexError, TypeError, AttributeError):
        raise ValueError(f"--set {key}: no such place in the scene "
                         "(lists take an index, e.g. bodies.0.velocity)") from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m meshless_plugin.impact``."""
    import meshless_plugin

    ap = argparse.ArgumentParser(
        prog="python -m meshless_plugin.impact",
        description="Run an explicit SPH impact scene (task = 'impact') and print its summary as JSON.",
        epilog="Exit codes: 0 ok; 2 bad scene, bad --set or missing file; 3 the run failed. "
               "Shipped scenes: python -m meshless_plugin scenes --kind impact.")
    ap.add_argument("--version", action="version", version=f"%(prog)s {meshless_plugin.__version__}")
    ap.add_argument("scene", help="impact scene TOML file, or the name of a shipped impact scene "
                                  "(e.g. plate_impact_al_cu_450)")
    ap.add_argument("--json", default=None, metavar="FILE", help="write the full result (JSON) to FILE")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a scene key by dotted path (repeatable), e.g. t_end=1e-6")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the impact command line; returns the exit code."""
    a = build_parser().parse_args(argv)
    try:
        path = resolve_scene(a.scene, "impact")
        scene = load_scene(str(path))
        for s in a.set:
            apply_override(scene, s)
        res = run_impact_scene(scene, a.json, str(path))
    except (ValueError, OSError) as err:
        text = str(err) if isinstance(err, ValueError) else f"{err.filename or ''}: {err.strerror}"
        print(f"error: {text}", file=sys.stderr)
        return 2
    except RuntimeError as err:
        print(f"error: {err}", file=sys.stderr)
        return 3
    print(json.dumps(clean_record({"status": res["status"], "summary": res["summary"],
                                   "energy": res["energy"], "performance": res["performance"]}),
                     indent=1, allow_nan=False))
    return 0 if res["status"] == "ok" else 3


if __name__ == "__main__":
    sys.exit(main())
