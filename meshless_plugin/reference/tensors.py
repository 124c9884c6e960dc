"""Cell-wise permeability tensors: normalisation to ``(n, dim, dim)`` and collective SPD checks."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
import numpy.typing as npt

from .._parallel import raise_collectively

__all__ = ["as_cell_tensors", "check_spd", "spe10_diagonal_tensor"]

TensorLike = float | npt.ArrayLike | Callable[[npt.NDArray[np.float64]], Any]


def as_cell_tensors(
    K: TensorLike,
    num_cells: int,
    dim: int,
    x: npt.NDArray[np.float64] | None = None,
    comm: Any = None,
    cell_ids: npt.NDArray[np.int64] | None = None,
    check: bool = True,
) -> npt.NDArray[np.float64]:
    """Permeability as one full ``(dim, dim)`` tensor per cell.

    Parameters
    ----------
    K : float, array or callable
        A scalar; a constant ``(dim,)`` diagonal or ``(dim, dim)`` tensor; per cell: ``(n,)``
        scalars, ``(n, dim)`` diagonals or ``(n, dim, dim)`` full tensors; or a callable ``K(x)`` of the cell centres
        ``x`` ``(n, dim)`` returning any of these.
    num_cells : int
        Number of cells ``n``.
    dim : int
        Spatial dimension.
    x : (n, dim) array, optional
        Cell centres, needed when ``K`` is callable.
    comm : MPI communicator, optional
        Errors are raised on all ranks together.
    cell_ids : (n,) int array, optional
        Global ids used in error messages (default ``0..n-1``).
    check : bool
        Check symmetry, finiteness and positive definiteness (:func:`check_spd`).

    Returns
    -------
    (n, dim, dim) array

    Examples
    --------
    >>> as_cell_tensors(2.0, 3, 2).shape
    (3, 2, 2)
    >>> as_cell_tensors([[1.0, 2.0]], 1, 2).tolist()
    [[[1.0, 0.0], [0.0, 2.0]]]
    """
    msg = None
    out = np.zeros((num_cells, dim, dim))
    try:
        if callable(K):
            if x is None:
                raise ValueError("a callable K needs the cell centres x")
            K = K(np.asarray(x))
        a = np.asarray(K, dtype=np.float64)
        if a.ndim == 0:
            out[:] = float(a) * np.eye(dim)
        elif a.shape == (dim, dim) and num_cells != dim:
            out[:] = a
        elif a.shape == (dim,) and num_cells != dim:
            out[:] = np.diag(a)
        elif a.shape == (num_cells,):
            out[:] = a[:, None, None] * np.eye(dim)
        elif a.shape == (num_cells, dim):
            out[:, np.arange(dim), np.arange(dim)] = a
        elif a.shape == (num_cells, dim, dim):
            out[:] = a
        elif a.shape == (dim, dim):  # ambiguous n == dim: a constant tensor
            out[:] = a
        else:
            raise ValueError(
                f"K has shape {a.shape}; expected (), ({dim}, {dim}), ({num_cells},), "
                f"({num_cells}, {dim}) or ({num_cells}, {dim}, {dim})"
            )
    except (TypeError, ValueError) as err:
        msg = f"bad permeability K: {err}"
    raise_collectively(comm, msg)
    if check:
        check_spd(out, comm=comm, cell_ids=cell_ids)
    return out


def check_spd(
    K: npt.NDArray[np.float64],
    comm: Any = None,
    cell_ids: npt.NDArray[np.int64] | None = None,
    rtol: float = 1e-12,
) -> None:
    """Raise ``ValueError`` on every rank if a tensor is not finite, symmetric and positive definite.

    The message names the first offending cell (its global id) and its tensor.

    Examples
    --------
    >>> check_spd(np.array([[[1.0, 0.0], [0.0, 1.0]]]))
    >>> check_spd(np.array([[[1.0, 2.0], [2.0, 1.0]]]))
    Traceback (most recent call last):
        ...
    ValueError: permeability of cell 0 is not positive definite (smallest eigenvalue -1): [[1.0, 2.0], [2.0, 1.0]]
    """
    ids = np.arange(len(K)) if cell_ids is None else np.asarray(cell_ids)
    msg = None
    finite = np.isfinite(K).all(axis=(1, 2))
    if not finite.all():
        c = int(np.flatnonzero(~finite)[0])
        msg = f"permeability of cell {int(ids[c])} is not finite: {K[c].tolist()}"
    else:
        scale = np.abs(K).max(axis=(1, 2))
        asym = np.abs(K - K.transpose(0, 2, 1)).max(axis=(1, 2)) > rtol * np.maximum(scale, 1e-300)
        if asym.any():
            c = int(np.flatnonzero(asym)[0])
            msg = f"permeability of cell {int(ids[c])} is not symmetric: {K[c].tolist()}"
        elif len(K):
            lam = np.linalg.eigvalsh(K)[:, 0]
            bad = lam <= 0.0
            if bad.any():
                c = int(np.flatnonzero(bad)[0])
                msg = (
                    f"permeability of cell {int(ids[c])} is not positive definite "
                    f"(smallest eigenvalue {lam[c]:.6g}): {K[c].tolist()}"
                )
    raise_collectively(comm, msg)


def spe10_diagonal_tensor(k: npt.NDArray[np.float64], dim: int) -> npt.NDArray[np.float64]:
    """Flatten an SPE10 array ``(ni, nj[, nk], 3)`` to per-cell diagonals in x-slowest cell order.

    Examples
    --------
    >>> spe10_diagonal_tensor(np.ones((2, 3, 3)), 2).shape
    (6, 2)
    """
    k = np.asarray(k, dtype=np.float64)
    return k.reshape(-1, 3)[:, :dim].copy() if k.ndim == dim + 1 else k[..., 0, :dim].reshape(-1, dim)
