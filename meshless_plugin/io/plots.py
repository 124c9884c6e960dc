"""Pictures a person would rather look at than read: fields and error-against-time plots (PNG)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .._parallel import raise_collectively
from .results import atomic_path

__all__ = ["plot_particle_field", "plot_error_vs_time", "plot_convergence"]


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
                        error: np.ndarray | None = None) -> None:
    """Picture of a 2D particle field (and of its signed error ``u_h - u`` on a diverging map centred
    at 0), gathered on and written by rank 0; a path that cannot be written raises ``ValueError`` on
    every rank."""
    x = cloud.gather_owned(cloud.x, root=0)
    v = cloud.gather_owned(np.asarray(values), root=0)
    e = cloud.gather_owned(np.asarray(error), root=0) if error is not None else None
    msg = None
    if cloud.comm.rank == 0:
        try:
            _field_figure(path, x, v, e, title)
        except ValueError as err:
            msg = str(err)
    raise_collectively(cloud.comm, msg)


def _field_figure(path: str, x: np.ndarray, v: np.ndarray, e: np.ndarray | None, title: str) -> None:
    plt = _plt()
    ncol = 2 if e is not None else 1
    fig, axes = plt.subplots(1, ncol, figsize=(5.2 * ncol, 4.4), squeeze=False)
    s = max(2.0, 4e4 / max(len(x), 1))
    if x.shape[1] >= 2:
        im = axes[0, 0].scatter(x[:, 0], x[:, 1], c=v, s=s, cmap="viridis", marker="s", linewidths=0)
        fig.colorbar(im, ax=axes[0, 0], label="u")
        if e is not None:
            lim = float(np.max(np.abs(e))) if len(e) else 1.0
            im = axes[0, 1].scatter(x[:, 0], x[:, 1], c=e, s=s, cmap="RdBu_r", vmin=-lim, vmax=lim,
                                    marker="s", linewidths=0)
            fig.colorbar(im, ax=axes[0, 1], label="u_h - u")
            axes[0, 1].set_title("signed error")
        for ax in axes[0]:
            ax.set_aspect("equal")
            ax.set_xlabel("x")
            ax.set_ylabel("y")
    else:
        axes[0, 0].plot(x[:, 0], v, ".")
        axes[0, 0].set_xlabel("x")
        axes[0, 0].set_ylabel("u")
    axes[0, 0].set_title(title or "solution")
    fig.tight_layout()
    _save(fig, path)


def plot_error_vs_time(path: str, records: Sequence[dict], title: str = "",
                       error_key: str = "l2_rel") -> None:
    """Log-log error against total run time, one line per method across resolutions."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for method, recs in _by_method(records).items():
        t = [r["times"]["total"] for r in recs]
        e = [r["error"][error_key] for r in recs]
        ax.loglog(t, e, "o-", label=method)
    ax.set_xlabel("total run time [s] (cloud or grid + coefficient + assemble + rhs + setup + solve)")
    ax.set_ylabel(f"relative error ({error_key})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    _save(fig, path)


def plot_convergence(path: str, records: Sequence[dict], title: str = "", error_key: str = "l2_rel") -> None:
    """Log-log error against the number of unknowns, one line per method."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for method, recs in _by_method(records).items():
        ax.loglog([r["n_dofs"] for r in recs], [r["error"][error_key] for r in recs], "o-", label=method)
    ax.set_xlabel("unknowns")
    ax.set_ylabel(f"relative error ({error_key})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    _save(fig, path)


def _by_method(records: Sequence[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in records:
        if "error" not in r:
            continue
        out.setdefault(r["label"], []).append(r)
    for v in out.values():
        v.sort(key=lambda r: r["n_dofs"])
    return out
