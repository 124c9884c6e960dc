"""Candidate search for the frictionless contact between bodies, (3.71)-(3.72) of [Thesis]_.

Contact acts between particles of different bodies near their free surfaces. Candidates within
``(1 + margin) d0`` are found with a KD-tree at fixed step intervals (a Verlet list), sorted, and
the penalty force of :func:`~meshless_plugin.impact.terms.contact_forces` is applied to the pairs
that are closer than ``d0`` (half the sum of the particle spacings). Pairs under tension carry no
force, so the bodies separate (3.71); under compression the normal force is transmitted and the
tangential one is zero (3.72).

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

__all__ = ["ContactSearch"]


class ContactSearch:
    """Verlet-list contact candidates between bodies.

    Parameters
    ----------
    body : (n,) int array
        Body index per particle.
    surface : (n,) bool array
        Particles that may touch another body (near a free surface).
    spacing : (n,) array
        Particle spacing ``V^(1/dim)``.
    K : (n,) array
        Bulk modulus of the particle's material.
    dim : int
    stiffness : float
        Penalty factor ``kappa``: ``k = kappa max(K_i, K_j) d0^(dim - 2)``.
    margin : float
        Candidate radius is ``(1 + margin) d0``.
    every : int
        Rebuild interval in steps.
    mass : (n,) array
        Particle masses; with the penalty stiffness they bound the time step while candidates
        exist (``dt <= 0.3 / omega``, ``omega = sqrt(k (1/m_i + 1/m_j))``), which keeps the
        energy error of the leapfrog integration of the penalty springs below ~1 % of the energy
        they store.
    weight : (n,) array, optional
        Per-particle weight of the penalty stiffness: in axisymmetry the reference radius, so
        that a pair's ``k`` is that of a ring per radian, ``k (R_i + R_j) / 2``.
    """

    def __init__(self, body: npt.NDArray, surface: npt.NDArray, spacing: npt.NDArray,
                 K: npt.NDArray, dim: int, stiffness: float = 2.0, margin: float = 0.5,
                 every: int = 5, mass: npt.NDArray | None = None,
                 weight: npt.NDArray | None = None) -> None:
        self.body = np.asarray(body)
        self.surface = np.flatnonzero(surface)
        self.spacing = spacing
        self.K = K
        self.dim = dim
        self.stiffness = stiffness
        self.margin = margin
        self.every = max(1, int(every))
        self.ca = np.zeros(0, np.int64)
        self.cb = np.zeros(0, np.int64)
        self.d0 = np.zeros(0)
        self.kc = np.zeros(0)
        self.mass = mass if mass is not None else np.ones(self.body.size)
        self.weight = weight
        self.omega_max = 0.0
        self.enabled = np.unique(self.body).size > 1 and stiffness > 0.0

    def __repr__(self) -> str:
        return (f"ContactSearch(enabled={self.enabled}, surface={self.surface.size}, "
                f"candidates={self.ca.size}, every={self.every})")

    def update(self, X: npt.NDArray, u: npt.NDArray, step: int) -> None:
        """Rebuild the candidate list from the positions ``X + u`` if ``step`` is a multiple of
        ``every``."""
        if not self.enabled or step % self.every:
            return
        s = self.surface
        xs = X[s, : self.dim] + u[s, : self.dim]
        rmax = (1.0 + self.margin) * float(self.spacing[s].max())
        tree = cKDTree(xs)
        ij = tree.query_pairs(rmax, output_type="ndarray")
        a, b = s[ij[:, 0]], s[ij[:, 1]]
        other = self.body[a] != self.body[b]
        a, b = a[other], b[other]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        order = np.lexsort((hi, lo))
        self.ca, self.cb = lo[order], hi[order]
        self.d0 = 0.5 * (self.spacing[self.ca] + self.spacing[self.cb])
        self.kc = (self.stiffness * np.maximum(self.K[self.ca], self.K[self.cb])
                   * self.d0 ** (self.dim - 2))
        if self.weight is not None:
            self.kc *= 0.5 * (self.weight[self.ca] + self.weight[self.cb])
        self._omega()

    def _omega(self) -> None:
        # highest angular frequency of a penalty spring between two candidates (time step bound)
        if self.ca.size:
            m = self.mass
            self.omega_max = float(np.sqrt(self.kc * (1.0 / m[self.ca] + 1.0 / m[self.cb])).max())
        else:
            self.omega_max = 0.0

    def state(self) -> dict[str, npt.NDArray]:
        """Arrays to checkpoint."""
        return {"ca": self.ca, "cb": self.cb, "d0": self.d0, "kc": self.kc}

    def restore(self, d: dict[str, npt.NDArray]) -> None:
        """Inverse of :meth:`state`."""
        self.ca, self.cb, self.d0, self.kc = d["ca"], d["cb"], d["d0"], d["kc"]
        self._omega()
