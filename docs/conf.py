"""Sphinx configuration: API reference from the docstrings (autodoc/autosummary + numpydoc), the
Markdown pages (MyST), and the demos rendered from their literate comments.

Build (warnings are errors, as in CI)::

    ./setup.sh -- python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))

import meshless_plugin  # noqa: E402

project = "meshless_plugin"
author = "meshless_plugin developers"
copyright = "meshless_plugin developers"
version = release = meshless_plugin.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_templates", "**/.ipynb_checkpoints"]
templates_path = ["_templates"]
html_theme = "alabaster"
html_theme_options = {"description": "Meshless (SPH) Darcy schemes, multiscale PCs and SPH impact for FEniCSx"}

# --- API reference
autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc "Parameters" sections give the types
numpydoc_show_class_members = False
numpydoc_validation_checks: set = set()
numpydoc_xref_param_type = False

# --- Markdown (the reports, the theory pages, the demos)
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]  # reports start at "##" under their title in a few places

# --- Demos: the literate comments of demos/*.py (jupytext "light" format) become Markdown pages
DEMOS = ROOT / "demos"
DEMO_PAGES = DOCS / "demos"


def demo_to_markdown(text: str, name: str) -> str:
    """Comment blocks become Markdown, code becomes ``python`` blocks (``# +`` / ``# -`` markers and
    the jupytext header dropped)."""
    lines = text.splitlines()
    if lines and lines[0].strip() == "# ---":  # jupytext header
        end = next(i for i in range(1, len(lines)) if lines[i].strip() == "# ---")
        lines = lines[end + 1:]
    out, code = [], []

    def flush():
        while code and not code[-1].strip():
            code.pop()
        while code and not code[0].strip():
            code.pop(0)
        if code:
            out.extend(["", "```python", *code, "```", ""])
        code.clear()

    in_md = False
    for line in lines:
        if line.strip() in ("# +", "# -"):
            continue
        if re.match(r"^#( |$)", line) and (in_md or not code or not code[-1].strip()):
            if not in_md:
                flush()
                in_md = True
            out.append(line[2:])
            continue
        if in_md and not line.strip():
            out.append("")
            in_md = False
            continue
        in_md = False
        code.append(line)
    flush()
    body = "\n".join(out).strip() + "\n"
    return body + f"\nThe script: `demos/{name}` (run with `./setup.sh -- python demos/{name}`).\n"


def write_demo_pages(app):
    DEMO_PAGES.mkdir(exist_ok=True)
    names = sorted(p.name for p in DEMOS.glob("demo_*.py"))
    for name in names:
        page = DEMO_PAGES / (Path(name).stem + ".md")
        text = demo_to_markdown((DEMOS / name).read_text(), name)
        if not page.exists() or page.read_text() != text:
            tmp = page.with_suffix(".md.tmp")
            tmp.write_text(text)
            tmp.replace(page)
    index = "\n".join([
        "# Demos", "", "Each page is a script of `demos/`, its comments rendered as text.", "",
        "```{toctree}", ":maxdepth: 1", "", *(Path(n).stem for n in names), "```", ""])
    idx = DEMO_PAGES / "index.md"
    if not idx.exists() or idx.read_text() != index:
        tmp = idx.with_suffix(".md.tmp")
        tmp.write_text(index)
        tmp.replace(idx)


# --- The thesis is cited in many docstrings as ``[Thesis]_``, each module with its own ``.. [Thesis]``
# entry. In the built docs it is one entry (references.rst): the per-docstring entries (and a
# "References" section left empty by that) are dropped before numpydoc renames them.
CITATION = re.compile(r"^\s*\.\. \[Thesis\]")


def drop_thesis_entries(app, what, name, obj, options, lines):
    out, skipping = [], False
    for line in lines:
        if CITATION.match(line):
            skipping = True
            continue
        if skipping and line.startswith(" ") and line.strip():
            continue
        skipping = False
        out.append(line)
    while out and not out[-1].strip():
        out.pop()
    if len(out) >= 2 and out[-1].strip() and set(out[-1].strip()) == {"-"} and out[-2].strip() == "References":
        del out[-2:]
    lines[:] = out + [""] if out else out


def setup(app):
    app.connect("builder-inited", write_demo_pages)
    app.connect("autodoc-process-docstring", drop_thesis_entries, priority=100)
