"""Private PETSc helpers: options pushed under a prefix and removed again, unused-option check."""

from __future__ import annotations

import ctypes
import subprocess
from contextlib import contextmanager
from functools import lru_cache
from typing import Any, Iterator

from petsc4py import PETSc

__all__ = ["pushed_options", "unused_options"]


def _fmt(v: Any) -> str | None:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return None
    return str(v)


@contextmanager
def pushed_options(prefix: str, options: dict[str, Any]) -> Iterator[None]:
    """Set ``options`` under ``prefix`` in the global options database, delete them on exit
    (as dolfinx's ``LinearProblem`` does)."""
    db = PETSc.Options()
    keys = []
    try:
        for k, v in options.items():
            key = f"{prefix}{str(k).lstrip('-')}"
            db.setValue(key, _fmt(v))
            keys.append(key)
        yield
    finally:
        for key in keys:
            if db.hasName(key):
                db.delValue(key)


@lru_cache(maxsize=1)
def _libpetsc() -> Any:
    import petsc4py.PETSc as mod

    try:
        out = subprocess.run(["ldd", mod.__file__], capture_output=True, text=True, check=False).stdout
        path = next(line.split("=>")[1].split()[0] for line in out.splitlines() if "libpetsc" in line)
        lib = ctypes.CDLL(path)
        lib.PetscOptionsUsed.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.POINTER(ctypes.c_int)]
        return lib
    except (OSError, StopIteration, IndexError, AttributeError):  # pragma: no cover
        return None


def unused_options(prefix: str, options: dict[str, Any]) -> list[str] | None:
    """Names (without prefix) of ``options`` that PETSc has not queried so far; ``None`` if unknown."""
    lib = _libpetsc()
    if lib is None:  # pragma: no cover
        return None
    unused = []
    for k in options:
        name = f"{prefix}{str(k).lstrip('-')}".encode()
        flag = ctypes.c_int(0)
        if lib.PetscOptionsUsed(None, name, ctypes.byref(flag)) != 0:  # pragma: no cover
            return None
        if not flag.value:
            unused.append(str(k))
    return unused
