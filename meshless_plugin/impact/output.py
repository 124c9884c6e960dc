"""Output of the impact module: VTU/PVD particle series (meshio), CSV probe histories, PNG plots
(matplotlib, Agg), checkpoints (NumPy ``.npz``)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from ..io import atomic_path, atomic_write
from ..io import write_csv as io_write_csv
from .state import ParticleState

__all__ = ["write_vtu", "write_pvd", "write_csv", "plot_probes", "plot_fields",
           "save_checkpoint", "load_checkpoint"]


def _point_data(st: ParticleState) -> dict[str, np.ndarray]:
    d: dict[str, np.ndarray] = {
        "velocity": st.v, "displacement": st.u, "pressure": st.p, "density": st.rho,
        "internal_energy": st.e, "plastic_strain": st.eps_p, "body": st.body.astype(np.float64),
        "sigma_xx": st.sigma[:, 0, 0], "sigma_yy": st.sigma[:, 1, 1],
        "sigma_xy": st.sigma[:, 0, 1], "sigma_zz": st.sigma[:, 2, 2],
    }
    for name, key in (("omega", "damage_volumetric"), ("alpha", "damage_shear"),
                      ("T", "temperature"), ("D", "dissipation_integral"),
                      ("d_rate", "dissipation_rate"), ("failed", "failed")):
        arr = getattr(st, name)
        if arr.size:
            d[key] = arr
    return {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in d.items()}


def write_vtu(path: str, st: ParticleState) -> None:
    """One VTU file of the particles (vertex cells) at their current positions, written to a
    temporary file in the same folder and renamed. A non-finite field is refused
    (``ValueError`` naming it): nothing non-finite is written as if it were a field."""
    import meshio

    pts = st.X + st.u
    data = _point_data(st)
    bad = [k for k, v in {"positions": pts, **data}.items() if not np.isfinite(v).all()]
    if bad:
        raise ValueError(f"write_vtu {path!r}: non-finite {', '.join(bad)}; not written")
    cells = [("vertex", np.arange(st.n, dtype=np.int64).reshape(-1, 1))]
    with atomic_path(path) as tmp:
        meshio.Mesh(pts, cells, point_data=data).write(str(tmp), file_format="vtu")


def write_pvd(path: str, entries: Sequence[tuple[float, str]]) -> None:
    """A ParaView collection listing ``(time, vtu file)`` entries (paths relative to ``path``)."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, f in entries:
        lines.append(f'    <DataSet timestep="{t:.9e}" group="" part="0" file="{f}"/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    with atomic_write(path) as fh:
        fh.write("\n".join(lines))


def write_csv(path: str, history: dict[str, npt.NDArray[np.float64]]) -> None:
    """Probe histories as CSV, one column per probe (a header row of the names, then one row per
    recorded time), through the package's one CSV writer :func:`meshless_plugin.io.write_csv`
    (written to a temporary file and renamed into place).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "h.csv"
    >>> write_csv(str(f), {"t": np.array([0.0, 1e-7]), "v": np.array([1.5, -2.0])})
    >>> print(f.read_text().strip())
    t,v
    0.0,1.5
    1e-07,-2.0
    """
    keys = list(history)
    cols = [np.asarray(history[k], np.float64).tolist() for k in keys]
    if len({len(c) for c in cols}) > 1:
        raise ValueError(f"write_csv: histories of different lengths "
                         f"{ {k: len(c) for k, c in zip(keys, cols)} }")
    if cols and not cols[0]:  # no sample yet: the header alone
        with atomic_write(path) as fh:
            fh.write(",".join(keys) + "\n")
        return
    io_write_csv(path, [dict(zip(keys, row)) for row in zip(*cols)])


def plot_probes(path: str, history: dict[str, npt.NDArray[np.float64]],
                names: Sequence[str], title: str = "") -> None:
    """PNG of probe histories against time in microseconds (stresses in GPa)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(history["t"]) * 1e6
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.6 * len(names)), squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        y = np.asarray(history[name])
        if "stress" in name:
            ax.plot(t, y / 1e9)
            ax.set_ylabel(f"{name} [GPa]")
        else:
            ax.plot(t, y)
            ax.set_ylabel(f"{name} [m/s]" if "velocity" in name else name)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [us]")
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(str(tmp), dpi=110, format="png")
    plt.close(fig)


def plot_fields(path: str, st: ParticleState, fields: Sequence[str], title: str = "") -> None:
    """PNG snapshot of particle fields (current positions; in 3D the ``x``-``y`` projection of
    the particles with ``z`` below the median), like Figs. 3.7-3.19 of the thesis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pd = _point_data(st)
    x = st.X + st.u
    sel = np.ones(st.n, bool) if st.dim == 2 else x[:, 2] <= np.median(x[:, 2])
    avail = [f for f in fields if f in pd]
    if not avail:
        return
    fig, axes = plt.subplots(len(avail), 1, figsize=(9, 1.6 + 1.8 * len(avail)), squeeze=False)
    for ax, name in zip(axes[:, 0], avail):
        val = pd[name]
        label = name
        if val.ndim == 2:  # vectors: the x component
            val, label = val[:, 0], f"{name}_x"
        sc = ax.scatter(x[sel, 0] * 1e3, x[sel, 1] * 1e3, c=val[sel], s=4, cmap="viridis")
        fig.colorbar(sc, ax=ax, label=label)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_ylabel("y [mm]")
    axes[-1, 0].set_xlabel("x [mm]")
    axes[0, 0].set_title(title or f"t = {st.t * 1e6:.3f} us")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(str(tmp), dpi=110, format="png")
    plt.close(fig)


def save_checkpoint(path: str, st: ParticleState, extra: dict[str, Any]) -> None:
    """State arrays, time, step and ``extra`` arrays (pairs, contact, integrator) in one npz."""
    data = {f"state/{k}": v for k, v in st.arrays().items()}
    data["meta/t"] = np.array(st.t)
    data["meta/step"] = np.array(st.step)
    data.update({f"extra/{k}": np.asarray(v) for k, v in extra.items()})
    with atomic_path(path) as tmp:  # same folder, same suffix (.npz), renamed into place
        with open(tmp, "wb") as fh:
            np.savez(fh, **data)


def load_checkpoint(path: str, st: ParticleState) -> dict[str, np.ndarray]:
    """Load a checkpoint into ``st`` (in place); returns the ``extra`` arrays."""
    with np.load(path) as z:
        for key in z.files:
            if key.startswith("state/"):
                name = key[6:]
                arr = getattr(st, name)
                if arr.shape != z[key].shape:
                    raise ValueError(f"checkpoint {path!r}: field {name!r} has shape "
                                     f"{z[key].shape}, the scene gives {arr.shape}")
                arr[...] = z[key]
        st.t = float(z["meta/t"])
        st.step = int(z["meta/step"])
        return {k[6:]: z[k].copy() for k in z.files if k.startswith("extra/")}
