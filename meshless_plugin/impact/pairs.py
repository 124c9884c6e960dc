r"""Reference-configuration pair lists of total-Lagrangian SPH, with symmetry-plane images and
corrected kernel gradients (2.36)-(2.38) of [Thesis]_.

In total-Lagrangian SPH the neighbours, kernel gradients and correction matrices live in the
reference configuration and are computed once. A symmetry plane ``x_a = c`` is represented by
mirror images ``X' = S X + 2 c e_a`` of the particles near it (``S`` flips the sign of component
``a``); the fields of an image follow from those of its source, ``v' = S v``, ``u' = S u``,
``P' = S P S``. Each pair stores the sign vector ``s = diag(S)`` (all ones for a real pair), so
images cost no memory beyond the pair list.

For pair ``(I, J)``, with ``g_IJ = grad_{X_I} W(X_J - X_I, h_IJ)`` (Eq. (2.31)) and
``h_IJ = (h_I + h_J)/2`` (Eq. (2.39)), the list stores

the separation ``dX = X_J' - X_I``, the kernel value and ``gfac = -W'/r`` (so ``g_IJ = gfac dX``),
plus per particle the correction matrix ``C_I`` of Eq. (2.37). The corrected gradient (2.36) of
``I`` is ``gsa = C_I g_IJ``, with ``sum_J V_J (X_J - X_I) (x) gsa = I`` (Eq. (2.38)); that of the
partner towards ``I`` is ``gsb = C_J' g_J'I = -(S C_J S) g_IJ``. Both are formed on the fly in the
step loop (per-particle ``C`` instead of per-pair vectors keeps the pair list small).

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Sequence

import numba
import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from ..kernels.splines import Kernel, get_kernel

__all__ = ["ReferencePairs", "build_reference_pairs", "update_corrections", "SymmetryPlane",
           "StepPairs", "build_step_pairs"]

SymmetryPlane = tuple[int, float]  # (axis, coordinate)


@dataclass
class ReferencePairs:
    """CSR pair list in the reference configuration (gather form: both ``(I, J)`` and ``(J, I)``).

    Attributes
    ----------
    indptr : (n + 1,) int64
    nbr : (n_pairs,) int32
        Source particle of the partner.
    code : (n_pairs,) uint8
        Mirror code: bit ``a`` set when the image flips component ``a`` (0 for real partners).
    dX : (n_pairs, 3)
        ``X_J' - X_I``.
    w : (n_pairs,)
        ``W(|dX|, h_IJ)``.
    gfac : (n_pairs,)
        ``-W'(r) / r``, so that the kernel gradient (2.31) is ``g = gfac dX``.
    C : (n, 3, 3)
        Correction matrices (2.37).
    active : (n_pairs,) uint8
        0 once the bond is broken by macrofracture.
    lam_min : (n,)
        Smallest eigenvalue of ``C^{-1}`` (about 1 inside the body, smaller at free surfaces).
    """

    indptr: npt.NDArray[np.int64]
    nbr: npt.NDArray[np.int32]
    code: npt.NDArray[np.uint8]
    dX: npt.NDArray[np.float64]
    w: npt.NDArray[np.float64]
    gfac: npt.NDArray[np.float64]
    C: npt.NDArray[np.float64]
    active: npt.NDArray[np.uint8]
    lam_min: npt.NDArray[np.float64]

    @property
    def sgn(self) -> npt.NDArray[np.float64]:
        """Sign vectors ``diag(S)`` of the partners, ``(n_pairs, 3)``."""
        bits = (self.code[:, None] >> np.arange(3, dtype=np.uint8)) & 1
        return 1.0 - 2.0 * bits

    @property
    def g(self) -> npt.NDArray[np.float64]:
        """Kernel gradients (2.31) ``grad_{X_I} W(X_J' - X_I)``, ``(n_pairs, 3)``."""
        return self.gfac[:, None] * self.dX

    @property
    def gsa(self) -> npt.NDArray[np.float64]:
        """Corrected gradients (2.36) ``C_I g_IJ`` (zero for broken bonds)."""
        owner = np.repeat(np.arange(self.C.shape[0]), np.diff(self.indptr))
        return np.einsum("kab,kb->ka", self.C[owner], self.g) * self.active[:, None]

    @property
    def n_pairs(self) -> int:
        """Number of directed pairs."""
        return int(self.nbr.size)

    def __repr__(self) -> str:
        n = self.indptr.size - 1
        return f"ReferencePairs(n={n}, pairs={self.n_pairs}, mean degree={self.n_pairs / max(n, 1):.1f})"


def _images(X: np.ndarray, planes: Sequence[SymmetryPlane], reach: float):
    """Mirror images of the particles within ``reach`` of the planes (one plane per axis)."""
    pts, src, sg = [], [], []
    by_axis: dict[int, list[float]] = {}
    for ax, c in planes:
        by_axis.setdefault(int(ax), []).append(float(c))
    axes = sorted(by_axis)
    choices = [[None] + by_axis[a] for a in axes]
    for combo in itertools.product(*choices):
        if all(c is None for c in combo):
            continue
        keep = np.ones(X.shape[0], bool)
        Y = X.copy()
        s = np.ones(3)
        for a, c in zip(axes, combo):
            if c is None:
                continue
            keep &= np.abs(X[:, a] - c) < reach
            Y[:, a] = 2.0 * c - X[:, a]
            s[a] = -1.0
        idx = np.flatnonzero(keep)
        pts.append(Y[idx])
        src.append(idx)
        sg.append(np.broadcast_to(s, (idx.size, 3)))
    if not pts:
        return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3))
    return np.vstack(pts), np.concatenate(src), np.vstack(sg)


@numba.njit(cache=True, parallel=True)
def _corrections(indptr, nbr, dX, gfac, V, active, dim, C, lam_min, relative):
    n = indptr.size - 1
    for I in numba.prange(n):
        M = np.zeros((3, 3))
        for k in range(indptr[I], indptr[I + 1]):
            if active[k] == 0:
                continue
            Vj = V[nbr[k]] * gfac[k]
            for a in range(3):
                for b in range(3):
                    M[a, b] += Vj * dX[k, a] * dX[k, b]
        for a in range(dim, 3):
            M[a, a] = 1.0
        # C = M^{-T}, Eq. (2.37); fall back to the identity when M is singular (isolated particle)
        det = np.linalg.det(M)
        tol = 1e-8
        if relative:  # M has the units of V / dim-volume (axisymmetry: a length)
            tr = 0.0
            for a in range(dim):
                tr += M[a, a]
            tol *= abs(tr / dim) ** dim
        if abs(det) < tol or det == 0.0:
            C[I] = np.eye(3)
            lam_min[I] = 0.0
            continue
        Minv = np.linalg.inv(M)
        C[I] = Minv.T
        Ms = np.ascontiguousarray(0.5 * (M[:dim, :dim] + M[:dim, :dim].T))
        lam_min[I] = np.linalg.eigvalsh(Ms)[0]


def update_corrections(pairs: ReferencePairs, V: np.ndarray, dim: int,
                       relative: bool = False) -> None:
    """Recompute ``C`` (2.37) and the corrected gradients after bonds were broken.

    ``C = I`` where the moment matrix ``M`` is singular: ``|det M| < 1e-8``, or with
    ``relative = True`` (for weights that are not volumes of dimension ``dim``, as the ring
    volumes ``R A`` of axisymmetry) ``|det M| < 1e-8 (tr M / dim)^dim``."""
    _corrections(pairs.indptr, pairs.nbr, pairs.dX, pairs.gfac, V, pairs.active, dim, pairs.C,
                 pairs.lam_min, bool(relative))


def build_reference_pairs(X: npt.ArrayLike, V: npt.ArrayLike, h: npt.ArrayLike,
                          body: npt.ArrayLike, dim: int, kernel: str | Kernel = "cubic",
                          planes: Sequence[SymmetryPlane] = (),
                          correct: bool = True) -> ReferencePairs:
    """Neighbour pairs within the kernel support, restricted to the same body.

    Parameters
    ----------
    X : (n, 3) array
        Reference positions.
    V : (n,) array
        Reference volumes.
    h : (n,) array
        Smoothing lengths.
    body : (n,) int array
        Body index; bodies interact only through contact.
    dim : {2, 3}
        Spatial dimension.
    kernel : str or Kernel
        ``"cubic"`` (Eq. (2.56)), ``"quintic"`` (2.57) or ``"wendland-c2"``.
    planes : sequence of (axis, coordinate)
        Symmetry planes.
    correct : bool
        Use the corrected gradient (2.36); otherwise ``gsa = g``, ``gsb = -g``.

    Examples
    --------
    >>> X = np.array([[i * 1.0, 0, 0] for i in range(5)])
    >>> p = build_reference_pairs(X, np.ones(5), np.full(5, 1.2), np.zeros(5, int), 2)
    >>> p.n_pairs
    14
    """
    kern = get_kernel(kernel)
    X = np.ascontiguousarray(np.asarray(X, np.float64))
    V = np.asarray(V, np.float64)
    h = np.asarray(h, np.float64)
    body = np.asarray(body)
    n = X.shape[0]
    reach = kern.support * float(h.max())
    Xd = X[:, :dim]
    tree = cKDTree(Xd)
    ij = tree.query_pairs(reach, output_type="ndarray")
    ii = np.concatenate([ij[:, 0], ij[:, 1]])
    jj = np.concatenate([ij[:, 1], ij[:, 0]])
    ss = np.ones((ii.size, 3))
    PX = X[jj]
    if planes:
        Y, src, sg = _images(X, planes, reach)
        if Y.shape[0]:
            sdm = tree.sparse_distance_matrix(cKDTree(Y[:, :dim]), reach, output_type="ndarray")
            gi = sdm["i"].astype(np.int64)
            gj = sdm["j"].astype(np.int64)
            ii = np.concatenate([ii, gi])
            jj = np.concatenate([jj, src[gj]])
            ss = np.vstack([ss, sg[gj]])
            PX = np.vstack([PX, Y[gj]])
    dX = PX - X[ii]
    r = np.linalg.norm(dX, axis=1)
    hij = 0.5 * (h[ii] + h[jj])
    keep = (body[ii] == body[jj]) & (r < kern.support * hij) & (r > 0.0)
    ii, jj, ss, dX, r, hij = ii[keep], jj[keep], ss[keep], dX[keep], r[keep], hij[keep]
    order = np.lexsort((jj, ii))
    ii, jj, ss, dX, r, hij = ii[order], jj[order], ss[order], dX[order], r[order], hij[order]
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(ii, minlength=n), out=indptr[1:])
    w = kern.W(r, hij, dim)
    dw = kern.dW(r, hij, dim)
    gfac = -(dw / r)  # g = grad_{X_I} W(X_J - X_I) = gfac dX, Eq. (2.31)
    npairs = ii.size
    C = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    lam = np.ones(n)
    active = np.ones(npairs, np.uint8)
    code = (((ss < 0) * np.array([1, 2, 4])).sum(axis=1)).astype(np.uint8)
    pairs = ReferencePairs(indptr=indptr, nbr=jj.astype(np.int32), code=code,
                           dX=np.ascontiguousarray(dX), w=w, gfac=np.ascontiguousarray(gfac),
                           C=C, active=active, lam_min=lam)
    if correct:
        update_corrections(pairs, V, dim)
    return pairs


@dataclass
class StepPairs:
    """The pair list the step loop reads: the active bonds of :class:`ReferencePairs` only, in
    structure-of-arrays form with the per-pair constants folded in (built once, and again after
    macrofracture cuts bonds).

    Attributes
    ----------
    indptr : (n + 1,) int64
    nbr : (n_active,) int32
    code : (n_active,) uint8
        Mirror code, as in :class:`ReferencePairs`; ``mirrored`` is False when all are 0.
    dX : (n_active, dim)
        ``X_J' - X_I``, only the ``dim`` components that can be non-zero.
    vg : (n_active,)
        ``V_J gfac``: ``V_J g_IJ = vg dX`` (2.31), the weight of the sums (2.45) and (2.50).
    half_indptr, half_nbr, half_code, half_dX : CSR arrays
        The half list for the force pass: each pair once, from the smaller index (``J > I``),
        plus the pairs of a particle with its own mirror image (``J = I``); the reaction on
        ``J`` follows from antisymmetry.
    half_vvg : (n_half,)
        ``V_I V_J gfac`` (symmetric in ``I, J``).
    half_hgc : (n_half,)
        Hourglass pair coefficient ``-alpha_hg V_I V_J (E_I + E_J) W_IJ / (4 |X_IJ|^2)``
        (Ganzenmueller 2015; symmetric in ``I, J``).
    mirrored : bool
    """

    indptr: npt.NDArray[np.int64]
    nbr: npt.NDArray[np.int32]
    code: npt.NDArray[np.uint8]
    dX: npt.NDArray[np.float64]
    vg: npt.NDArray[np.float64]
    half_indptr: npt.NDArray[np.int64]
    half_nbr: npt.NDArray[np.int32]
    half_code: npt.NDArray[np.uint8]
    half_dX: npt.NDArray[np.float64]
    half_vvg: npt.NDArray[np.float64]
    half_hgc: npt.NDArray[np.float64]
    mirrored: bool

    def __repr__(self) -> str:
        n = self.indptr.size - 1
        return (f"StepPairs(n={n}, pairs={self.nbr.size}, half={self.half_nbr.size}, "
                f"dim={self.dX.shape[1]}, mirrored={self.mirrored})")


def build_step_pairs(pairs: ReferencePairs, V: npt.ArrayLike, E: npt.ArrayLike, dim: int,
                     hourglass: float) -> StepPairs:
    """Compact the active bonds of ``pairs`` into a :class:`StepPairs` list.

    Parameters
    ----------
    pairs : ReferencePairs
    V : (n,) array
        Reference volumes.
    E : (n,) array
        Young's modulus of each particle's material (hourglass stiffness).
    dim : {2, 3}
    hourglass : float
        Hourglass coefficient ``alpha_hg``.

    Examples
    --------
    >>> X = np.array([[i * 1.0, 0, 0] for i in range(5)])
    >>> p = build_reference_pairs(X, np.ones(5), np.full(5, 1.2), np.zeros(5, int), 2)
    >>> sp = build_step_pairs(p, np.ones(5), np.ones(5), 2, 0.05)
    >>> sp.dX.shape, sp.half_nbr.size
    ((14, 2), 7)
    """
    V = np.asarray(V, np.float64)
    E = np.asarray(E, np.float64)
    n = pairs.indptr.size - 1
    keep = pairs.active != 0
    owner = np.repeat(np.arange(n), np.diff(pairs.indptr))[keep]
    nbr = pairs.nbr[keep]
    dX = np.ascontiguousarray(pairs.dX[keep, :dim])
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(owner, minlength=n), out=indptr[1:])
    code = np.ascontiguousarray(pairs.code[keep])
    gfac = pairs.gfac[keep]
    # half list: J > I, and the images of I itself
    half = (nbr > owner) | ((nbr == owner) & (code != 0))
    ho, hn = owner[half], nbr[half]
    hX = pairs.dX[keep][half]
    R2 = np.einsum("ij,ij->i", hX, hX)
    hgc = (-0.25 * hourglass) * V[ho] * V[hn] * (E[ho] + E[hn]) * pairs.w[keep][half] / R2
    half_indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(ho, minlength=n), out=half_indptr[1:])
    return StepPairs(indptr=indptr, nbr=np.ascontiguousarray(nbr), code=code, dX=dX,
                     vg=V[nbr] * gfac, half_indptr=half_indptr,
                     half_nbr=np.ascontiguousarray(hn), half_code=np.ascontiguousarray(code[half]),
                     half_dX=np.ascontiguousarray(hX[:, :dim]), half_vvg=V[ho] * V[hn] * gfac[half],
                     half_hgc=hgc, mirrored=bool(code.any()))
