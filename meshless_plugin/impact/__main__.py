"""``python -m meshless_plugin.impact SCENE.toml [--json OUT] [--set key=value ...]``.

A stand-alone runner for impact scenes (the package CLI ``python -m meshless_plugin run`` routes
``task = "impact"`` scenes to the same :func:`~meshless_plugin.impact.scene.run_impact_scene`).
``--set`` overrides scene keys with dotted paths, e.g. ``--set t_end=1e-6`` or
``--set bodies.0.velocity=[2000.0,0,0]`` (values are parsed as TOML).
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib

from .scene import load_scene, run_impact_scene


def apply_override(scene: dict, assignment: str) -> None:
    """Apply one ``dotted.key=value`` override (value parsed as a TOML value)."""
    key, _, raw = assignment.partition("=")
    if not _:
        raise ValueError(f"--set needs key=value, got {assignment!r}")
    value = tomllib.loads(f"v = {raw}")["v"]
    parts = key.split(".")
    node = scene
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m meshless_plugin.impact", description=__doc__)
    ap.add_argument("scene")
    ap.add_argument("--json", default=None)
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args(argv)
    scene = load_scene(a.scene)
    for s in a.set:
        apply_override(scene, s)
    res = run_impact_scene(scene, a.json, a.scene)
    print(json.dumps({"status": res["status"], "summary": res["summary"],
                      "energy": res["energy"], "performance": res["performance"]}, indent=1))
    return 0 if res["status"] == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
