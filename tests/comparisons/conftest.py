"""Shared fixture of the comparisons/ smoke tests: load a script of comparisons/ as a module."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def comparison():
    """``comparison("isotropic/tables")`` imports ``comparisons/isotropic/tables.py``."""

    def load(name: str):
        path = ROOT / "comparisons" / f"{name}.py"
        spec = importlib.util.spec_from_file_location("_cmp_" + name.replace("/", "_"), path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load
