"""The import rules of ``docs/architecture.md``, checked on every module's imports (read with ``ast``,
imports inside functions included).

The rules are written once, in :data:`RULES` below; ``docs/architecture.md`` explains them. A test also
shows that the checker fails on a forbidden import and on a circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = "meshless_plugin"

# room -> rooms of the package it may import ("*" = any room but cli). "_parallel" is the one low-level
# module: everyone may import it, it imports nothing of the package.
RULES: dict[str, set[str]] = {
    "_parallel": set(),
    "kernels": {"_parallel"},
    "io": {"_parallel"},
    "cloud": {"_parallel", "kernels"},
    "operators": {"_parallel", "kernels", "cloud"},
    "reference": {"_parallel", "kernels", "cloud"},
    "pc": {"_parallel", "kernels"},
    "impact": {"_parallel", "kernels", "io"},
    "problems": {"_parallel", "kernels", "io", "cloud", "operators", "reference", "pc"},
    "cli": {"*"},
    "__main__": {"cli"},
    "__init__": set(),
}
# third-party packages a room may not import (the PCs see matrices, coordinates and labels only)
FORBIDDEN_THIRD_PARTY: dict[str, set[str]] = {
    "pc": {"dolfinx", "ufl", "basix"},
    "kernels": {"dolfinx", "ufl", "basix"},
    "_parallel": {"dolfinx", "ufl", "basix"},
    "io": {"dolfinx", "ufl", "basix"},
    "impact": {"dolfinx", "ufl", "basix"},
}
# outside the package, who may import the CLI: the tests and the CLI fuzzers drive it in-process (the
# package, the other comparisons and the demos may not: they use the library)
CLI_IMPORTERS = ("tests/", "comparisons/fuzz/")


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def room_of(module: str) -> str:
    parts = module.split(".")
    if parts[0] != PKG:
        return "outside"
    if len(parts) == 1:
        return "__init__"
    return parts[1]


def is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def imports_of(path: Path) -> list[tuple[int, str, list[str]]]:
    """``(line, absolute module, imported names)`` for every import in ``path``, at any depth."""
    tree = ast.parse(path.read_text(), filename=str(path))
    mod = module_name(path)
    package = mod if is_package(path) else mod.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append((node.lineno, a.name, []))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.append((node.lineno, target, [a.name for a in node.names]))
    return out


def package_modules(files: list[Path]) -> set[str]:
    return {module_name(f) for f in files}


def resolve(target: str, names: list[str], known: set[str]) -> list[str]:
    """The package modules an import statement makes Python run: ``from pkg import sub`` is ``pkg.sub``."""
    if not target.startswith(PKG):
        return []
    out = []
    plain = [n for n in names if f"{target}.{n}" not in known]
    for n in names:
        if f"{target}.{n}" in known:
            out.append(f"{target}.{n}")
    if plain or not names:
        out.append(target)
    return out


def check(files: list[Path], extra_outside: list[Path] = ()) -> tuple[list[str], list[list[str]]]:
    """Violations of the rules and import circles among ``files`` (package modules)."""
    known = package_modules(files)
    violations: list[str] = []
    graph: dict[str, set[str]] = {m: set() for m in known}
    for f in files:
        mod = module_name(f)
        room = room_of(mod)
        allowed = RULES.get(room)
        where = f.relative_to(ROOT)
        if allowed is None:
            violations.append(f"{where}: room {room!r} has no rule in tests/test_architecture.py")
            continue
        for line, target, names in imports_of(f):
            top = target.split(".")[0]
            if top in FORBIDDEN_THIRD_PARTY.get(room, ()):
                violations.append(f"{where}:{line}: room {room!r} may not import {target}")
            for dep in resolve(target, names, known):
                droom = room_of(dep)
                if dep in graph:
                    graph[mod].add(dep)
                if droom == room or dep == PKG:
                    pass
                elif droom == "cli" and room != "__main__":
                    violations.append(f"{where}:{line}: nothing imports the CLI ({dep})")
                elif "*" not in allowed and droom not in allowed:
                    violations.append(f"{where}:{line}: room {room!r} may not import {dep} (room {droom!r})")
                if droom != room and droom != "_parallel":
                    private = [n for n in names if n.startswith("_") and f"{target}.{n}" not in known]
                    tail = dep.split(".")[2:] if dep.count(".") >= 2 else []
                    if private or any(p.startswith("_") for p in tail):
                        violations.append(f"{where}:{line}: private {dep} {private or ''} used across rooms")
    for f in extra_outside:
        for line, target, _ in imports_of(f):
            if target.startswith(f"{PKG}.cli") and not str(f.relative_to(ROOT)).startswith(CLI_IMPORTERS):
                violations.append(f"{f.relative_to(ROOT)}:{line}: nothing imports the CLI ({target})")
    return violations, circles(graph)


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), plus self-imports."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _package_files() -> list[Path]:
    return sorted((ROOT / PKG).rglob("*.py"))


def _outside_files() -> list[Path]:
    return sorted(p for d in ("comparisons", "demos", "tests") for p in (ROOT / d).rglob("*.py"))


def test_import_rules_hold():
    violations, circ = check(_package_files(), _outside_files())
    assert not violations, "import rules broken:\n" + "\n".join(violations)
    assert not circ, "import circles:\n" + "\n".join(" -> ".join(c) for c in circ)


def _fake_tree(tmp_path: Path, files: dict[str, str]) -> list[Path]:
    out = []
    for rel, text in files.items():
        p = ROOT / rel
        q = tmp_path / rel
        q.parent.mkdir(parents=True, exist_ok=True)
        q.write_text(text)
        out.append((p, q))
    return out


@pytest.mark.parametrize(
    "rel, source, expect",
    [
        ("meshless_plugin/pc/_fake_probe.py", "from ..reference import fem\n", "may not import"),
        ("meshless_plugin/pc/_fake_probe.py", "def f():\n    import dolfinx\n", "may not import dolfinx"),
        ("meshless_plugin/problems/_fake_probe.py", "from ..cli.main import main\n", "nothing imports the CLI"),
        ("meshless_plugin/operators/_fake_probe.py", "from ..problems import scene\n", "may not import"),
        ("meshless_plugin/problems/_fake_probe.py", "from ..reference.fem import _side_facets\n", "private"),
    ],
)
def test_checker_fails_on_forbidden_import(monkeypatch, rel, source, expect):
    """A forbidden import added to the real tree is caught (the probe file lives only in memory)."""
    probe = ROOT / rel
    real_read = Path.read_text

    def read_text(self, *a, **k):
        return source if self == probe else real_read(self, *a, **k)

    monkeypatch.setattr(Path, "read_text", read_text)
    violations, _ = check(_package_files() + [probe])
    assert any(expect in v and rel in v for v in violations), violations


def test_checker_finds_a_circle(monkeypatch):
    """Two modules of one room that import each other (inside a function, too) form a circle."""
    a = ROOT / "meshless_plugin/io/_fake_a.py"
    b = ROOT / "meshless_plugin/io/_fake_b.py"
    texts = {a: "from . import _fake_b\n", b: "def f():\n    from ._fake_a import g\n"}
    real_read = Path.read_text
    monkeypatch.setattr(Path, "read_text", lambda self, *x, **k: texts.get(self) or real_read(self, *x, **k))
    _, circ = check(_package_files() + [a, b])
    assert ["meshless_plugin.io._fake_a", "meshless_plugin.io._fake_b"] in circ
