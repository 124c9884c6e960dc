r"""Distributed point clouds with one ghost layer.

A :class:`PointCloud` holds, on each rank, the particles it owns followed by its ghosts: copies of the
particles owned by other ranks that lie within the kernel support of an owned particle. Global indices
are contiguous per rank (rank ``r`` owns ``[offset, offset + n_owned)``), as PETSc's ownership ranges
are, so the rows of an assembled ``MPIAIJ`` matrix are exactly the owned particles.

Smoothing lengths follow Eq. (2.5): ``h_I = f * h_p,I`` with ``h_p`` the local inter-particle spacing;
pairs use the symmetrised length of Eq. (2.39) and a particle's support radius is Eq. (2.40) times the
kernel's support factor.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from mpi4py import MPI

from .._parallel import raise_collectively

__all__ = ["PointCloud", "SIDE_NAMES", "side_bit"]

SIDE_NAMES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")


def side_bit(name: str) -> int:
    """Bit of a box side in :attr:`PointCloud.boundary_tags`."""
    try:
        return 1 << SIDE_NAMES.index(name)
    except ValueError:
        raise ValueError(f"unknown boundary side {name!r}: choose from {', '.join(SIDE_NAMES)}") from None


@dataclass
class PointCloud:
    """Particles of one rank: ``n_owned`` owned ones first, then the ghosts.

    Attributes
    ----------
    comm : MPI communicator
    x : (n_local, dim) array
        Coordinates.
    volume : (n_local,) array
        Particle volumes ``V_J`` (Eq. (2.8)).
    h : (n_local,) array
        Smoothing lengths ``h_I = f * h_p`` (Eq. (2.5)).
    n_owned : int
        Number of owned particles; ``x[:n_owned]`` are owned.
    global_index : (n_local,) int64 array
        Global index of every local particle (owned ones are ``offset + arange(n_owned)``).
    boundary_tags : (n_local,) int array
        Bit mask of the boundary parts a particle lies on (box sides ``xmin..zmax`` or mesh tags).
    normal : (n_local, dim) array
        Unit outward normal of boundary particles; zero in the interior.
    spacing : (n_local,) array
        Inter-particle spacing ``h_p``.
    """

    comm: Any
    x: npt.NDArray[np.float64]
    volume: npt.NDArray[np.float64]
    h: npt.NDArray[np.float64]
    n_owned: int
    global_index: npt.NDArray[np.int64]
    n_global: int
    boundary_tags: npt.NDArray[np.int64]
    normal: npt.NDArray[np.float64]
    spacing: npt.NDArray[np.float64]
    smoothing_factor: float = 1.0
    ghost_owner: npt.NDArray[np.int32] = field(default_factory=lambda: np.zeros(0, np.int32))
    #: for every rank q, the owned local indices this rank sends to q as ghosts (empty for itself)
    send_plan: list[npt.NDArray[np.int64]] = field(default_factory=list)
    #: free-form record of where the cloud came from (layout, mesh, function space, ...)
    origin: dict[str, Any] = field(default_factory=dict)
    #: extra per-particle arrays (owned then ghosts), e.g. ``"cell"``: the grid cell of a particle
    fields: dict[str, npt.NDArray[Any]] = field(default_factory=dict)

    # ------------------------------------------------------------------ basic properties
    @property
    def dim(self) -> int:
        return int(self.x.shape[1])

    @property
    def n_local(self) -> int:
        return int(self.x.shape[0])

    @property
    def n_ghosts(self) -> int:
        return self.n_local - self.n_owned

    @property
    def offset(self) -> int:
        """First global index of this rank's owned particles (PETSc's ``rstart``). Collective: every
        rank must ask, since a rank that owns nothing learns its offset from the others."""
        off = int(self.comm.exscan(self.n_owned) or 0) if self.comm.size > 1 else 0
        return off

    @property
    def owned(self) -> slice:
        return slice(0, self.n_owned)

    def boundary_mask(self, sides: list[str] | str | None = None) -> npt.NDArray[np.bool_]:
        """Local particles on the given sides (``"all"``/``None``: any boundary)."""
        if sides is None or sides == "all":
            return self.boundary_tags != 0
        bits = 0
        for s in [sides] if isinstance(sides, str) else sides:
            bits |= side_bit(s)
        return (self.boundary_tags & bits) != 0

    # ------------------------------------------------------------------ ghost updates
    def ghost_update(self, values: npt.ArrayLike) -> npt.NDArray[Any]:
        """Return ``values`` on all local particles, given on the owned ones (first axis).

        The ghost entries are filled from their owners with the send plan recorded when the ghosts
        were built (one ``alltoall``), so fields known only on owned particles (a dolfinx Function,
        a cell-wise permeability array) can be used by the assembly.
        """
        v = np.asarray(values)
        if v.shape[0] == self.n_local:
            v = v[: self.n_owned]
        if v.shape[0] != self.n_owned:
            raise ValueError(f"ghost_update needs {self.n_owned} owned values, got {v.shape[0]}")
        if self.comm.size == 1:
            return np.array(v)
        send = [v[idx] for idx in self.send_plan]  # one entry per rank, empty for this rank
        recv = self.comm.alltoall(send)
        parts = [v] + [recv[q] for q in range(self.comm.size) if q != self.comm.rank]
        out = np.concatenate(parts, axis=0) if len(parts) > 1 else np.array(v)
        if out.shape[0] != self.n_local:  # pragma: no cover - plan and ghosts are built together
            raise RuntimeError("ghost update size mismatch")
        return out

    def gather_owned(self, values: npt.ArrayLike, root: int | None = None) -> npt.NDArray[Any]:
        """Gather an owned-particle array in global order (on every rank, or on ``root``)."""
        v = np.asarray(values)[: self.n_owned]
        if self.comm.size == 1:
            return np.array(v)
        if root is None:
            return np.concatenate(self.comm.allgather(v), axis=0)
        parts = self.comm.gather(v, root=root)
        return np.concatenate(parts, axis=0) if parts is not None else np.zeros(0)

    def __repr__(self) -> str:
        return (
            f"PointCloud(dim={self.dim}, n_global={self.n_global}, n_owned={self.n_owned}, "
            f"n_ghosts={self.n_ghosts}, f={self.smoothing_factor}, ranks={self.comm.size})"
        )


def build_ghosts(
    comm: Any,
    x: npt.NDArray[np.float64],
    fields: dict[str, npt.NDArray[Any]],
    radius: float,
) -> tuple[npt.NDArray[np.float64], dict[str, npt.NDArray[Any]], npt.NDArray[np.int32], list]:
    """Exchange the owned particles that lie within ``radius`` of another rank's bounding box.

    Returns the ghost coordinates, ghost fields, ghost owners and the send plan (owned local indices
    sent to each rank, in rank order). One ``allgather`` of bounding boxes and one ``alltoall``.
    """
    size, rank = comm.size, comm.rank
    dim = x.shape[1]
    if size == 1:
        empty = {k: v[:0] for k, v in fields.items()}
        return x[:0], empty, np.zeros(0, np.int32), [np.zeros(0, np.int64)]
    if len(x):
        lo, hi = x.min(axis=0), x.max(axis=0)
    else:
        lo, hi = np.full(dim, np.inf), np.full(dim, -np.inf)
    boxes = comm.allgather((lo, hi))
    plan: list[npt.NDArray[np.int64]] = []
    send_x, send_f = [], []
    for q in range(size):
        if q == rank:
            plan.append(np.zeros(0, np.int64))
            send_x.append(x[:0])
            send_f.append({k: v[:0] for k, v in fields.items()})
            continue
        qlo, qhi = boxes[q]
        inside = np.all((x >= qlo - radius) & (x <= qhi + radius), axis=1)
        idx = np.flatnonzero(inside).astype(np.int64)
        plan.append(idx)
        send_x.append(x[idx])
        send_f.append({k: v[idx] for k, v in fields.items()})
    recv_x = comm.alltoall(send_x)
    recv_f = comm.alltoall(send_f)
    order = [q for q in range(size) if q != rank]
    gx = np.concatenate([recv_x[q] for q in order], axis=0) if order else x[:0]
    gf = {k: np.concatenate([recv_f[q][k] for q in order], axis=0) for k in fields}
    owners = np.concatenate([np.full(len(recv_x[q]), q, np.int32) for q in order])
    # the ghost update sends in the same order: plan[q] for every q != rank
    return gx, gf, owners, plan


def assemble_cloud(
    comm: Any,
    x_owned: npt.NDArray[np.float64],
    volume_owned: npt.NDArray[np.float64],
    spacing_owned: npt.NDArray[np.float64],
    smoothing_factor: float,
    ghost_radius_factor: float,
    boundary_tags: npt.NDArray[np.int64] | None = None,
    normals: npt.NDArray[np.float64] | None = None,
    origin: dict[str, Any] | None = None,
    global_offset: int | None = None,
    extra_fields: dict[str, npt.NDArray[Any]] | None = None,
) -> PointCloud:
    """Make a :class:`PointCloud` from the particles each rank owns, adding one ghost layer.

    ``ghost_radius_factor`` is the kernel support in units of ``h`` (2 for the cubic spline): the
    ghosts are the particles of other ranks within ``factor * max(h)`` of this rank's bounding box,
    which covers the symmetrised support of Eq. (2.40).
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    x_owned = np.ascontiguousarray(np.atleast_2d(np.asarray(x_owned, dtype=np.float64)))
    n = x_owned.shape[0]
    dim = x_owned.shape[1]
    msg = None
    if not (1 <= dim <= 3):
        msg = f"points must have 1, 2 or 3 coordinates, got shape {x_owned.shape}"
    elif not np.all(np.isfinite(x_owned)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(x_owned), axis=1))[0])
        msg = f"point {bad} has a non-finite coordinate {x_owned[bad].tolist()}"
    elif smoothing_factor <= 0 or not np.isfinite(smoothing_factor):
        msg = f"smoothing_factor must be positive, got {smoothing_factor}"
    volume_owned = np.broadcast_to(np.asarray(volume_owned, np.float64), (n,)).copy()
    spacing_owned = np.broadcast_to(np.asarray(spacing_owned, np.float64), (n,)).copy()
    if msg is None and n and not (np.all(volume_owned > 0) and np.all(np.isfinite(volume_owned))):
        bad = int(np.flatnonzero(~(volume_owned > 0))[0])
        msg = f"point {bad} has a non-positive volume {volume_owned[bad]}"
    raise_collectively(comm, msg)
    h_owned = smoothing_factor * spacing_owned  # Eq. (2.5): h = f * h_p
    tags = np.zeros(n, np.int64) if boundary_tags is None else np.asarray(boundary_tags, np.int64)
    nrm = np.zeros((n, dim)) if normals is None else np.asarray(normals, np.float64).reshape(n, dim)
    if global_offset is None:
        global_offset = int(comm.exscan(n) or 0) if comm.size > 1 else 0
    n_global = int(comm.allreduce(n)) if comm.size > 1 else n
    gidx = global_offset + np.arange(n, dtype=np.int64)
    hmax = float(comm.allreduce(float(h_owned.max()) if n else 0.0, op=MPI.MAX))
    fields = {"volume": volume_owned, "h": h_owned, "gidx": gidx, "tags": tags, "normal": nrm,
              "spacing": spacing_owned}
    extra = dict(extra_fields or {})
    for k, v in extra.items():
        fields[f"extra:{k}"] = np.asarray(v)
    gx, gf, owners, plan = build_ghosts(comm, x_owned, fields, ghost_radius_factor * hmax * 1.000001)
    return PointCloud(
        comm=comm,
        x=np.ascontiguousarray(np.concatenate([x_owned, gx], axis=0)),
        volume=np.concatenate([volume_owned, gf["volume"]]),
        h=np.concatenate([h_owned, gf["h"]]),
        n_owned=n,
        global_index=np.concatenate([gidx, gf["gidx"]]).astype(np.int64),
        n_global=n_global,
        boundary_tags=np.concatenate([tags, gf["tags"]]).astype(np.int64),
        normal=np.concatenate([nrm, gf["normal"]], axis=0),
        spacing=np.concatenate([spacing_owned, gf["spacing"]]),
        smoothing_factor=float(smoothing_factor),
        ghost_owner=owners,
        send_plan=plan if comm.size > 1 else [],
        origin=dict(origin or {}),
        fields={k: np.concatenate([np.asarray(v), gf[f"extra:{k}"]]) for k, v in extra.items()},
    )
