"""The particle state of the impact module: one dataclass of per-particle arrays.

Tensors are stored as ``(n, 3, 3)`` arrays also in 2D (plane strain: the ``zz`` components of
``F`` stay 1 and of the velocity gradient 0). Optional physics allocate their arrays only when
enabled; otherwise the fields are empty ``(0,)`` arrays and the step loop skips them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
import numpy.typing as npt

__all__ = ["ParticleState", "create_state", "FIELD_NAMES"]

Array = npt.NDArray[np.float64]

#: per-particle fields written to VTU and checked for finiteness
FIELD_NAMES = ("u", "v", "F", "S", "p", "sigma", "e", "rho", "eps_p", "omega", "alpha", "T",
               "D", "d_rate", "failed")


@dataclass
class ParticleState:
    """Per-particle fields of a total-Lagrangian SPH solid.

    Attributes
    ----------
    dim : int
        2 (plane strain, ``z`` unused) or 3.
    X : (n, 3)
        Reference positions (fixed).
    u, v, a : (n, 3)
        Displacement (current position ``x = X + u``), velocity, acceleration.
    m, V0, rho0, h : (n,)
        Mass, reference volume, reference density, smoothing length (fixed).
    body, mat : (n,) int32
        Body and material index.
    F : (n, 3, 3)
        Deformation gradient, Eq. (2.45).
    S : (n, 3, 3)
        Effective (undamaged) Cauchy stress deviator, Eq. (3.32).
    p : (n,)
        Effective EOS pressure, Eq. (3.28).
    sigma : (n, 3, 3)
        Cauchy stress with damage and artificial viscosity, Eq. (2.61).
    P : (n, 3, 3)
        First Piola-Kirchhoff stress ``J sigma F^-T`` used in Eq. (2.50).
    e : (n,)
        Specific internal energy, Eq. (2.52).
    rho : (n,)
        Density from ``det F``, Eq. (2.44).
    eps_p : (n,)
        Equivalent plastic strain.
    c : (n,)
        Longitudinal sound speed (for the time step, Eq. (2.62)).
    q_hg : (n,)
        Heating rate of the hourglass control [W/kg].
    lam_dot : (n,) or (0,)
        Plastic rate multiplier (second order radial return only).
    omega, alpha, D, failed : (n,) or (0,)
        Volumetric and shear damage, dissipation integral of Eq. (3.38), macrofracture flag.
    T, d_rate : (n,) or (0,)
        Temperature (heating), dissipation rate ``d_M + d_F`` [W/m^3].
    t : float
        Time.
    step : int
        Step counter.
    """

    dim: int
    X: Array
    u: Array
    v: Array
    a: Array
    m: Array
    V0: Array
    rho0: Array
    h: Array
    body: npt.NDArray[np.int32]
    mat: npt.NDArray[np.int32]
    F: Array
    S: Array
    p: Array
    sigma: Array
    P: Array
    e: Array
    rho: Array
    eps_p: Array
    c: Array
    q_hg: Array
    lam_dot: Array = field(default_factory=lambda: np.zeros(0))
    omega: Array = field(default_factory=lambda: np.zeros(0))
    alpha: Array = field(default_factory=lambda: np.zeros(0))
    D: Array = field(default_factory=lambda: np.zeros(0))
    failed: Array = field(default_factory=lambda: np.zeros(0))
    T: Array = field(default_factory=lambda: np.zeros(0))
    d_rate: Array = field(default_factory=lambda: np.zeros(0))
    t: float = 0.0
    step: int = 0

    @property
    def n(self) -> int:
        """Number of particles."""
        return self.X.shape[0]

    @property
    def x(self) -> Array:
        """Current positions ``X + u``."""
        return self.X + self.u

    def arrays(self) -> dict[str, np.ndarray]:
        """All array fields by name (for checkpoints)."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if isinstance(getattr(self, f.name), np.ndarray)}

    def kinetic_energy(self) -> float:
        """``sum 1/2 m |v|^2``."""
        return float(0.5 * np.sum(self.m * np.einsum("ij,ij->i", self.v, self.v)))

    def internal_energy(self) -> float:
        """``sum m e``."""
        return float(np.sum(self.m * self.e))

    def __repr__(self) -> str:
        return f"ParticleState(n={self.n}, dim={self.dim}, t={self.t:.4g}, step={self.step})"


def create_state(X: Array, V0: Array, h: Array, body: npt.ArrayLike, mat: npt.ArrayLike,
                 rho0: Array, v0: Array, dim: int, *, second_order: bool = False,
                 damage: bool = False, heating: bool = False, fracture: bool = False,
                 T0: Array | None = None, omega0: Array | None = None) -> ParticleState:
    """Allocate a state at rest in its reference configuration with initial velocity ``v0``."""
    n = X.shape[0]
    X3 = np.zeros((n, 3))
    X3[:, : X.shape[1]] = X
    v = np.zeros((n, 3))
    v[:, : v0.shape[1]] = v0
    eye = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    z = np.zeros
    st = ParticleState(
        dim=dim, X=X3, u=z((n, 3)), v=v, a=z((n, 3)), m=rho0 * V0, V0=V0.copy(),
        rho0=rho0.copy(), h=h.copy(), body=np.asarray(body, np.int32),
        mat=np.asarray(mat, np.int32), F=eye, S=z((n, 3, 3)), p=z(n), sigma=z((n, 3, 3)),
        P=z((n, 3, 3)), e=z(n), rho=rho0.copy(), eps_p=z(n), c=z(n), q_hg=z(n),
    )
    if second_order:
        st.lam_dot = z(n)
    if damage:
        st.omega = omega0.copy() if omega0 is not None else z(n)
        st.alpha = z(n)
    if damage or heating or fracture:
        st.D = z(n)
        st.d_rate = z(n)
    if fracture:
        st.failed = z(n)
    if heating:
        st.T = T0.copy() if T0 is not None else np.full(n, 293.0)
    return st
