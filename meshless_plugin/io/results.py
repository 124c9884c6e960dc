"""Result records as JSON/CSV, written atomically by rank 0 (no half-written files).

Every writer goes through :func:`atomic_write` (an open file) or :func:`atomic_path` (a temporary
file name for writers such as meshio or matplotlib): the data goes to a temporary file in the target's
folder, is flushed to disk and renamed onto the target, so a reader (or an interrupted run) sees the
old file, the new file or none, never a truncated one. JSON is strict: a non-finite number becomes
``null`` and the record lists where under ``non_finite`` (``write_json_atomic``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Iterable, Iterator

import numpy as np

__all__ = ["clean_record", "strict_record", "atomic_write", "atomic_path", "write_json_atomic", "write_csv",
           "write_columns_csv", "flatten"]


def clean_record(rec: Any) -> Any:
    """JSON-ready copy: drops private keys (``_...``), converts numpy scalars/arrays, NaN -> None."""
    return strict_record(rec)[0]


def strict_record(rec: Any, where: str = "") -> tuple[Any, list[str]]:
    """:func:`clean_record` and the dotted keys where a non-finite number became ``None``.

    >>> strict_record({"error": {"l2": float("nan"), "max": 1.0}, "v": [1.0, float("inf")]})
    ({'error': {'l2': None, 'max': 1.0}, 'v': [1.0, None]}, ['error.l2', 'v[1]'])
    """
    bad: list[str] = []
    if isinstance(rec, dict):
        out = {}
        for k, v in rec.items():
            if str(k).startswith("_"):
                continue
            out[str(k)], b = strict_record(v, f"{where}.{k}" if where else str(k))
            bad += b
        return out, bad
    if isinstance(rec, np.ndarray):
        rec = rec.tolist()
    if isinstance(rec, (list, tuple)):
        items = []
        for i, v in enumerate(rec):
            c, b = strict_record(v, f"{where}[{i}]")
            items.append(c)
            bad += b
        return items, bad
    if isinstance(rec, (np.bool_, bool)):
        return bool(rec), bad
    if isinstance(rec, np.integer):
        return int(rec), bad
    if isinstance(rec, (np.floating, float)):
        v = float(rec)
        return (v, bad) if math.isfinite(v) else (None, [where or "value"])
    return rec, bad


@contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **open_kw: Any) -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path`` for writing and rename it onto ``path`` when the block
    ends without an exception (otherwise the temporary file is removed and ``path`` is untouched)."""
    with atomic_path(path) as tmp, open(tmp, mode, **open_kw) as fh:
        yield fh
        fh.flush()


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path next to ``path`` with the same suffix (for writers that take a file name, such
    as meshio or matplotlib), renamed onto ``path`` when the block ends without an exception."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.stem}.", suffix=p.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:  # on disk before the rename
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json_atomic(path: str | os.PathLike, data: Any) -> None:
    """Write strict JSON (no NaN/Infinity tokens) to a temporary file next to ``path`` and rename it
    into place. A non-finite number is written as ``null``; a dictionary record then gets
    ``non_finite``: the dotted keys that were not finite (the status of those values)."""
    clean, bad = strict_record(data)
    if bad and isinstance(clean, dict):
        clean["non_finite"] = bad
    with atomic_write(path) as fh:
        json.dump(clean, fh, indent=2, allow_nan=False)
        fh.write("\n")


def flatten(rec: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"error": {"l2": 1}}`` -> ``{"error.l2": 1}``."""
    out: dict[str, Any] = {}
    for k, v in rec.items():
        if str(k).startswith("_"):
            continue
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = clean_record(v)
    return out


def write_csv(path: str | os.PathLike, records: Iterable[dict[str, Any]]) -> None:
    """Flattened records as CSV (union of the keys, in first-seen order; ``None``/NaN as empty cells),
    written to a temporary file and renamed into place.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> write_csv(d / "r.csv", [{"a": 1, "b": {"c": 2.5}}, {"a": 3, "d": None}])
    >>> print((d / "r.csv").read_text().strip())
    a,b.c,d
    1,2.5,
    3,,
    """
    rows = [flatten(r) for r in records]
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with atomic_write(path, newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow(r)


def write_columns_csv(path: str | os.PathLike, columns: dict[str, Any]) -> None:
    """Columns of equal length (``{"t": [...], "v": [...]}``) as CSV, through :func:`write_csv`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> write_columns_csv(d / "h.csv", {"t": [0.0, 0.5], "v": [1, 2]})
    >>> print((d / "h.csv").read_text().strip())
    t,v
    0.0,1
    0.5,2
    """
    keys = list(columns)
    cols = [np.asarray(columns[k]).tolist() for k in keys]
    if len({len(c) for c in cols}) > 1:
        sizes = ", ".join(f"{k}: {len(c)}" for k, c in zip(keys, cols))
        raise ValueError(f"write_columns_csv: columns differ in length ({sizes})")
    write_csv(path, [dict(zip(keys, row)) for row in zip(*cols)])
