"""Pictures a person would rather look at than read: fields and error-against-time plots (PNG)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .._parallel import raise_collectively
from .results import atomic_path

__all__ = ["plot_particle_field", "plot_error_vs_time", "plot_convergence", "pareto_front"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str) -> None:
    """Save a figure as PNG through a temporary file next to ``path`` (renamed into place)."""
    plt = _plt()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
    except OSError as err:
        raise ValueError(f"cannot write the picture {str(path)!r}: {err.strerror or err}") from None
    finally:
        plt.close(fig)


def plot_particle_field(path: str, cloud: Any, values: np.ndarray, title: str = "",
                        error: np.ndarray | None = None, mask: np.ndarray | None = None) -> None:
    """Picture of a 2D particle field (and of its signed error ``u_h - u`` on a diverging map centred
    at 0), gathered on and written by rank 0; grid data (particles on a full lattice) drawn as an
    image. ``mask`` (owned particles) keeps only some, e.g. the cells of a cell layout. A path that
    cannot be written raises ``ValueError`` on every rank."""
    n = cloud.n_owned
    keep = np.ones(n, bool) if mask is None else np.asarray(mask, bool)[:n]

    def gather(a: np.ndarray) -> np.ndarray:
        parts = cloud.comm.gather(np.asarray(a)[:n][keep], root=0)
        return np.concatenate(parts, axis=0) if parts is not None else np.zeros(0)

    x = gather(cloud.x)
    v = gather(np.asarray(values))
    e = gather(np.asarray(error)) if error is not None else None
    msg = None
    if cloud.comm.rank == 0:
        try:
            _field_figure(path, x, v, e, title)
        except ValueError as err:
            msg = str(err)
    raise_collectively(cloud.comm, msg)


def _lattice(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(xs, ys, index)`` when the 2D points are a full tensor lattice (grid data), else ``None``."""
    xs, ix = np.unique(np.round(x[:, 0], 12), return_inverse=True)
    ys, iy = np.unique(np.round(x[:, 1], 12), return_inverse=True)
    if len(xs) * len(ys) != len(x) or len(x) < 4:
        return None
    return xs, ys, iy * len(xs) + ix


def _image(fig: Any, ax: Any, x: np.ndarray, v: np.ndarray, cmap: str, label: str, lim: float | None = None):
    """Grid data as an image (pcolormesh of the lattice), scattered data as a triangulated colour field."""
    kw = {"cmap": cmap}
    if lim is not None:
        kw.update(vmin=-lim, vmax=lim)
    lat = _lattice(x)
    if lat is not None:
        xs, ys, idx = lat
        grid = np.full(len(xs) * len(ys), np.nan)
        grid[idx] = v
        im = ax.pcolormesh(xs, ys, grid.reshape(len(ys), len(xs)), shading="nearest", **kw)
    else:
        im = ax.tripcolor(x[:, 0], x[:, 1], v, shading="gouraud", **kw)
    fig.colorbar(im, ax=ax, label=label)


def _field_figure(path: str, x: np.ndarray, v: np.ndarray, e: np.ndarray | None, title: str) -> None:
    plt = _plt()
    ncol = 2 if e is not None else 1
    fig, axes = plt.subplots(1, ncol, figsize=(5.4 * ncol, 4.4), squeeze=False)
    if x.shape[1] >= 2:
        _image(fig, axes[0, 0], x, v, "viridis", "pressure u (scene units)")
        if e is not None:
            lim = float(np.max(np.abs(e))) if len(e) else 1.0
            _image(fig, axes[0, 1], x, e, "RdBu_r", "signed error u_h - u (scene units)", lim=lim or 1.0)
            axes[0, 1].set_title("signed error (diverging map centred at 0)")
        for ax in axes[0]:
            ax.set_aspect("equal")
            ax.set_xlabel("x (scene length unit)")
            ax.set_ylabel("y (scene length unit)")
    else:
        axes[0, 0].plot(x[:, 0], v, ".")
        axes[0, 0].set_xlabel("x (scene length unit)")
        axes[0, 0].set_ylabel("pressure u (scene units)")
    axes[0, 0].set_title(title or "solution")
    fig.tight_layout()
    _save(fig, path)


_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "<", ">", "h", "*", "p")
_STYLES = ("-", "--", "-.", ":")


def _style(i: int) -> dict[str, Any]:
    """Marker, line style and colour of the i-th series: no two series look alike, so identical
    series drawn on top of each other stay visible (open markers of different shapes)."""
    return {"marker": _MARKERS[i % len(_MARKERS)], "linestyle": _STYLES[(i // 3) % len(_STYLES)],
            "color": f"C{i % 10}", "markerfacecolor": "none", "markersize": 7 - (i % 3)}


def pareto_front(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """The (time, error) points that no other point beats in both: lowest error for its time.

    Examples
    --------
    >>> pareto_front([(1.0, 1e-2), (2.0, 1e-3), (3.0, 5e-3), (4.0, 1e-4)])
    [(1.0, 0.01), (2.0, 0.001), (4.0, 0.0001)]
    """
    front: list[tuple[float, float]] = []
    best = float("inf")
    for t, e in sorted(points):
        if e < best:
            front.append((t, e))
            best = e
    return front


def plot_error_vs_time(path: str, records: Sequence[dict], title: str = "",
                       error_key: str = "l2_rel") -> None:
    """Log-log error against total run time, one series per method across resolutions, and the Pareto
    front (the lowest error reached for its time over all methods)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.4, 5.0))
    pts = []
    for i, (method, recs) in enumerate(_by_method(records).items()):
        t = [r["times"]["total"] for r in recs]
        e = [r["error"][error_key] for r in recs]
        pts += list(zip(t, e))
        ax.loglog(t, e, label=method, **_style(i))
    front = pareto_front(pts)
    if front:
        ax.loglog(*zip(*front), color="k", linewidth=3, alpha=0.25, label="Pareto front", zorder=0)
    ax.set_xlabel("total run time [s] (grid or cloud + coefficient + assemble + rhs + setup + solve)")
    ax.set_ylabel(f"relative error {error_key} [-]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title)
    fig.tight_layout()
    _save(fig, path)


def plot_convergence(path: str, records: Sequence[dict], title: str = "", error_key: str = "l2_rel") -> None:
    """Log-log error against the number of unknowns, one series per method."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.4, 5.0))
    for i, (method, recs) in enumerate(_by_method(records).items()):
        ax.loglog([r["n_dofs"] for r in recs], [r["error"][error_key] for r in recs], label=method, **_style(i))
    ax.set_xlabel("unknowns [-]")
    ax.set_ylabel(f"relative error {error_key} [-]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title)
    fig.tight_layout()
    _save(fig, path)


def _by_method(records: Sequence[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in records:
        if "error" not in r or r["error"].get("l2_rel") is None:
            continue
        out.setdefault(r["label"], []).append(r)
    for v in out.values():
        v.sort(key=lambda r: r["n_dofs"])
    return out
