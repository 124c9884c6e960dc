r"""Kernel gradients (2.31)-(2.34), corrected gradients (2.36)-(2.38) and the tensors N (4.30),
N~ (4.42), Gamma (4.32) and Gamma* (4.46)-(4.48), for inspection and tests.

The operators in :mod:`meshless_plugin.operators` compute the same quantities row by row inside
their assembly loop and never store them; :func:`compute_sph_terms` stores them per pair and per
particle, so that they can be checked and plotted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from .._parallel import raise_collectively
from . import rows as _rows
from .splines import Kernel, get_kernel

__all__ = ["GRADIENTS", "gradient_id", "SPHTerms", "compute_sph_terms", "corrected_gradient_of"]

#: names of the kernel gradient definitions and their equation numbers
GRADIENTS = {
    "standard": (_rows.GRAD_STANDARD, "Eq. (2.31)"),
    "normalized-full": (_rows.GRAD_NORMALIZED_FULL, "Eq. (2.32)"),
    "normalized": (_rows.GRAD_NORMALIZED, "Eq. (2.33)"),
    "normalized-pair": (_rows.GRAD_NORMALIZED_PAIR, "Eq. (2.34)"),
}
_ALIASES = {"2.31": "standard", "2.32": "normalized-full", "2.33": "normalized", "2.34": "normalized-pair"}


def gradient_id(name: str) -> int:
    """Integer id of a gradient definition given by name or equation number (``"2.31"``...)."""
    key = _ALIASES.get(str(name), str(name))
    if key not in GRADIENTS:
        raise ValueError(
            f"unknown gradient {name!r}: choose one of {', '.join(GRADIENTS)} "
            f"(or the equation numbers {', '.join(_ALIASES)})"
        )
    return GRADIENTS[key][0]


@dataclass
class SPHTerms:
    """Per-pair and per-particle SPH quantities of the owned particles.

    Per pair (aligned with ``Neighbours.indices``): ``dx`` (r_J - r_I), ``r``, ``w``, ``g`` (kernel
    gradient of the chosen definition), ``gs`` (corrected gradient, Eq. (2.36)).
    Per owned particle: ``C`` (2.37), ``N`` (4.30), ``Nt`` (4.42), ``Gamma`` (4.32), ``Gamma_star``
    (4.46), ``det_rel`` (det of ``C^{-1}`` over its scale; ~0 means singular).
    """

    dx: npt.NDArray[np.float64]
    r: npt.NDArray[np.float64]
    w: npt.NDArray[np.float64]
    g: npt.NDArray[np.float64]
    gs: npt.NDArray[np.float64]
    C: npt.NDArray[np.float64]
    N: npt.NDArray[np.float64]
    Nt: npt.NDArray[np.float64]
    Gamma: npt.NDArray[np.float64]
    Gamma_star: npt.NDArray[np.float64]
    det_rel: npt.NDArray[np.float64]


@numba.njit(cache=True)
def _all_terms(n_owned, x, V, h, indptr, indices, kid, sigma, gdef,
               dx, r, w, g, gs, C, N, Nt, Gam, Gs, det_rel):
    dim = x.shape[1]
    maxdeg = 0
    for I in range(n_owned):
        maxdeg = max(maxdeg, indptr[I + 1] - indptr[I])
    sdx = np.zeros((maxdeg, dim))
    sr = np.zeros(maxdeg)
    sw = np.zeros(maxdeg)
    sg = np.zeros((maxdeg, dim))
    sgs = np.zeros((maxdeg, dim))
    for I in range(n_owned):
        a = indptr[I]
        n = _rows.row_gradients(I, x, V, h, indptr, indices, kid, sigma, gdef, sdx, sr, sw, sg, True)
        det_rel[I] = _rows.correction_matrix(n, a, indices, V, sdx, sg, C[I])
        _rows.row_tensors(n, a, indices, V, sdx, sr, sg, C[I], sgs, N[I], Nt[I], Gam[I], Gs[I])
        for k in range(n):
            r[a + k] = sr[k]
            w[a + k] = sw[k]
            for c in range(dim):
                dx[a + k, c] = sdx[k, c]
                g[a + k, c] = sg[k, c]
                gs[a + k, c] = sgs[k, c]


def compute_sph_terms(cloud, neighbours, kernel: str | Kernel = "cubic",
                      gradient: str = "standard", check: bool = True) -> SPHTerms:
    """Kernel gradients, corrected gradients and tensors of every owned particle.

    Raises a collective ``ValueError`` naming the particle when a correction matrix (2.37) is
    singular (``check=True``).
    """
    k = get_kernel(kernel)
    dim = cloud.dim
    m = neighbours.n_pairs
    n = cloud.n_owned
    out = SPHTerms(
        dx=np.zeros((m, dim)), r=np.zeros(m), w=np.zeros(m), g=np.zeros((m, dim)),
        gs=np.zeros((m, dim)), C=np.zeros((n, dim, dim)), N=np.zeros((n, dim)),
        Nt=np.zeros((n, dim)), Gamma=np.zeros((n, dim, dim)), Gamma_star=np.zeros((n, dim, dim)),
        det_rel=np.zeros(n),
    )
    _all_terms(n, cloud.x, cloud.volume, cloud.h, neighbours.indptr, neighbours.indices, k.kid,
               k.sigma(dim), gradient_id(gradient), out.dx, out.r, out.w, out.g, out.gs, out.C,
               out.N, out.Nt, out.Gamma, out.Gamma_star, out.det_rel)
    if check:
        raise_collectively(cloud.comm, singular_correction_message(cloud, out.det_rel))
    return out


def singular_correction_message(cloud, det_rel: npt.NDArray[np.float64], tol: float = 1e-10) -> str | None:
    """Error text naming the first particle whose correction matrix (2.37) is singular, or None."""
    bad = np.flatnonzero(~(np.abs(det_rel) > tol))
    if not bad.size:
        return None
    I = int(bad[0])
    return (f"singular correction matrix C (Eq. (2.37)) at particle {int(cloud.global_index[I])} "
            f"at {cloud.x[I].tolist()} (relative determinant {det_rel[I]:.3g}); {bad.size} particle(s) "
            "affected: its neighbours do not span the space (too few or collinear): increase "
            "smoothing_factor or fix the particle layout")


def corrected_gradient_of(u: npt.ArrayLike, cloud, neighbours, terms: SPHTerms) -> npt.NDArray[np.float64]:
    r"""Corrected SPH gradient :math:`\langle\nabla u\rangle_I = \sum_J V_J (u_J - u_I) \nabla^* W_{IJ}`
    (Eqs. (2.27), (4.31)) at the owned particles, from values ``u`` on all local particles."""
    u = np.asarray(u, dtype=np.float64)
    rows = np.repeat(np.arange(cloud.n_owned), np.diff(neighbours.indptr))
    cols = neighbours.indices
    coef = (cloud.volume[cols] * (u[cols] - u[rows]))[:, None] * terms.gs
    out = np.zeros((cloud.n_owned, cloud.dim))
    np.add.at(out, rows, coef)
    return out
