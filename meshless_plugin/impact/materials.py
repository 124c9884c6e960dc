r"""Material cards for the impact module: Mie-Gruneisen EOS, von Mises strength, damage, heating.

The cards follow Tables 3.7-3.8 of [Thesis]_ (Al 2024-T4, Al 6082-T6, Cu OFHC 1/2 hard, PMMA), the
titanium of section 3.4.1 (damage parameters) and the copper of section 3.4.3.

Notes
-----
Parameters the thesis does not give are marked in :attr:`Material.notes` and were filled in as
follows (all are scene-overridable):

* the bulk sound speed of titanium is ``sqrt(K0 / rho)`` from ``K0 = 123.4 GPa``; its slope
  ``S1``, ``gamma0`` and ``a`` and its yield stress ``Y0`` are Steinberg's Ti-6Al-4V values (1991);
* the damage exponent ``beta`` of Eq. (3.34) is not printed; ``beta = 1`` matches the unit of
  ``B`` ((Pa s)^-1);
* the specific heats of Al, Cu and PMMA are handbook values (they only matter with ``heating``);
* ``Ti-6Al-4V`` is Steinberg's card (1996) without its non-linear work hardening (``Ep = 0``).

A scene can define its own cards with ``[[materials]]`` tables (from scratch or from a ``base``
card); :func:`check_material` checks every parameter against :data:`PARAM_RANGES`.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["Material", "MATERIALS", "get_material", "check_material", "material_table", "N_PARAM",
           "PARAM_INDEX", "PARAM_RANGES"]


@dataclass(frozen=True)
class Material:
    """One material card (SI units).

    Attributes
    ----------
    name : str
        Card name.
    rho0 : float
        Reference density [kg/m^3].
    G : float
        Shear modulus ``mu_0`` [Pa] (Table 3.7).
    c0, S1, S2, S3, gamma0, a : float
        Mie-Gruneisen parameters of Eq. (3.28) (Table 3.8); the bulk modulus is ``rho0 c0^2``.
    Y0 : float
        Initial yield stress [Pa] (Table 3.7).
    Ep : float
        Linear isotropic hardening modulus ``dY/d eps_p`` [Pa] (``E_p`` of Table 3.7).
    cv : float
        Specific heat [J/(kg K)] (Eq. (3.23)).
    alpha_v : float
        Volume expansion coefficient [1/K] (thermo-elastic term of Eq. (3.23)).
    T0 : float
        Initial temperature [K].
    B, beta, sigma_star, eta0, C_alpha, eps_u_star, Lambda_omega, Lambda_alpha, D_star : float
        Damage parameters of Eq. (3.34) and the macrofracture threshold ``D_*`` of Eq. (3.38)
        [J/kg]; ``D_star = inf`` disables fracture for that material.
    omega0 : float
        Initial micro-void concentration (seed for the growth terms of Eq. (3.34)).
    """

    name: str
    rho0: float
    G: float
    c0: float
    S1: float
    S2: float = 0.0
    S3: float = 0.0
    gamma0: float = 2.0
    a: float = 0.0
    Y0: float = 1.0e30
    Ep: float = 0.0
    cv: float = 500.0
    alpha_v: float = 0.0
    T0: float = 293.0
    B: float = 0.0
    beta: float = 1.0
    sigma_star: float = 1.0e30
    eta0: float = 1.0e30
    C_alpha: float = 0.0
    eps_u_star: float = 1.0e30
    Lambda_omega: float = 0.0
    Lambda_alpha: float = 0.0
    D_star: float = math.inf
    omega0: float = 1.0e-4
    notes: str = field(default="", compare=False)

    @property
    def K(self) -> float:
        """Bulk modulus at the reference state, ``rho0 c0^2`` (Eq. (3.29) at ``mu = 0``)."""
        return self.rho0 * self.c0**2

    @property
    def E(self) -> float:
        """Young's modulus ``9 K G / (3 K + G)``."""
        return 9.0 * self.K * self.G / (3.0 * self.K + self.G)

    @property
    def nu(self) -> float:
        """Poisson's ratio ``(3K - 2G) / (2 (3K + G))``."""
        return (3.0 * self.K - 2.0 * self.G) / (2.0 * (3.0 * self.K + self.G))

    @property
    def c_L(self) -> float:
        """Longitudinal (uniaxial-strain) wave speed ``sqrt((K + 4G/3) / rho0)``."""
        return math.sqrt((self.K + 4.0 * self.G / 3.0) / self.rho0)

    @property
    def HEL(self) -> float:
        """Hugoniot elastic limit ``(1 - nu) / (1 - 2 nu) Y0`` (uniaxial strain)."""
        return (1.0 - self.nu) / (1.0 - 2.0 * self.nu) * self.Y0

    def with_overrides(self, **kw: Any) -> "Material":
        """A copy with some parameters replaced; unknown names raise ``ValueError``."""
        names = {f.name for f in fields(self)}
        bad = sorted(set(kw) - names)
        if bad:
            raise ValueError(
                f"material {self.name!r}: unknown parameter(s) {', '.join(bad)}; "
                f"known: {', '.join(sorted(names))}"
            )
        return replace(self, **kw)

    def as_dict(self) -> dict[str, Any]:
        """All parameters as a plain dict (for JSON output)."""
        d = asdict(self)
        d["D_star"] = None if math.isinf(self.D_star) else self.D_star
        return d


MATERIALS: dict[str, Material] = {
    # Tables 3.7 and 3.8
    "Al2024-T4": Material("Al2024-T4", rho0=2785.0, G=28.6e9, c0=5328.0, S1=1.338, gamma0=2.0,
                          a=0.48, Y0=260e6, Ep=700e6, cv=875.0, alpha_v=6.9e-5),
    "Al6082-T6": Material("Al6082-T6", rho0=2700.0, G=26.8e9, c0=5240.0, S1=1.4, gamma0=1.97,
                          a=0.48, Y0=250e6, Ep=130e6, cv=896.0, alpha_v=6.9e-5),
    "Cu-OFHC": Material("Cu-OFHC", rho0=8930.0, G=47.7e9, c0=3940.0, S1=1.489, gamma0=2.02,
                        a=0.47, Y0=120e6, Ep=0.0, cv=383.0, alpha_v=5.0e-5),
    "PMMA": Material("PMMA", rho0=1180.0, G=2.68e9, c0=2600.0, S1=1.52, gamma0=1.0, a=0.0,
                     Y0=200e6, Ep=300e6, cv=1466.0, alpha_v=2.1e-4),
    # section 3.4.1: titanium with the damage parameters of the spall test
    "Ti": Material("Ti", rho0=4530.0, G=43.4e9, c0=math.sqrt(123.4e9 / 4530.0), S1=1.028,
                   gamma0=1.23, a=0.17, Y0=1.33e9, Ep=0.0, cv=520.7, alpha_v=2.52e-5,
                   B=507e-5, beta=1.0, sigma_star=4.0e9, eta0=75.0, C_alpha=0.8,
                   eps_u_star=0.35, Lambda_omega=49.31, Lambda_alpha=750.0, D_star=75e3,
                   notes="S1, gamma0, a, Y0 from Steinberg Ti-6Al-4V; beta=1 assumed"),
    # Ti-6Al-4V (Steinberg, "Equation of state and strength properties of selected materials",
    # LLNL UCRL-MA-106439, 1996): rho0, G0, c0, S1, gamma0, b (here a), Y0; Steinberg's work
    # hardening Y0 (1 + beta eps_p)^n (beta = 12, n = 0.1, Ymax = 2.12 GPa) has no linear
    # equivalent, Ep = 0; cv and 3 x the linear expansion coefficient are handbook values
    "Ti-6Al-4V": Material("Ti-6Al-4V", rho0=4419.0, G=41.9e9, c0=5130.0, S1=1.028,
                          gamma0=1.23, a=0.17, Y0=1.33e9, Ep=0.0, cv=526.0, alpha_v=2.6e-5,
                          notes="Steinberg 1996 (no work hardening: Ep = 0); cv, alpha_v "
                                "handbook"),
    # section 3.4.3: the copper plates (E = 110 GPa, nu = 0.3, Y0 = 120 MPa)
    "Cu-3.4.3": Material("Cu-3.4.3", rho0=8900.0, G=110e9 / 2.6,
                         c0=math.sqrt(110e9 / (3 * 0.4) / 8900.0), S1=1.489, gamma0=2.02,
                         a=0.47, Y0=120e6, Ep=0.0, cv=383.0, alpha_v=5.0e-5,
                         notes="S1, gamma0, a from Cu OFHC (Table 3.8)"),
}

#: order of the columns of :func:`material_table` (read by the JIT-compiled terms)
PARAM_NAMES = ("rho0", "G", "c0", "S1", "S2", "S3", "gamma0", "a", "Y0", "Ep", "cv", "alpha_v",
               "T0", "B", "beta", "sigma_star", "eta0", "C_alpha", "eps_u_star", "Lambda_omega",
               "Lambda_alpha", "D_star", "omega0", "K", "E")
PARAM_INDEX = {name: i for i, name in enumerate(PARAM_NAMES)}
N_PARAM = len(PARAM_NAMES)


#: allowed range of each parameter: (low, high, low open?, unit); every bound finite except
#: ``D_star`` (``inf`` disables fracture)
PARAM_RANGES: dict[str, tuple[float, float, bool, str]] = {
    "rho0": (0.0, 1e5, True, "kg/m^3"), "G": (0.0, 1e13, True, "Pa"),
    "c0": (0.0, 1e5, True, "m/s"), "S1": (0.0, 10.0, False, "1"), "S2": (-100.0, 100.0, False, "1"),
    "S3": (-100.0, 100.0, False, "1"), "gamma0": (0.0, 10.0, False, "1"),
    "a": (0.0, 10.0, False, "1"), "Y0": (0.0, 1e30, True, "Pa"), "Ep": (0.0, 1e13, False, "Pa"),
    "cv": (0.0, 1e5, True, "J/(kg K)"), "alpha_v": (0.0, 1.0, False, "1/K"),
    "T0": (0.0, 1e5, True, "K"), "B": (0.0, 1e10, False, "1/(Pa s)"),
    "beta": (0.0, 10.0, True, "1"), "sigma_star": (0.0, 1e30, True, "Pa"),
    "eta0": (0.0, 1e30, True, "Pa s"), "C_alpha": (0.0, 1e3, False, "1"),
    "eps_u_star": (0.0, 1e30, True, "1"), "Lambda_omega": (0.0, 1e6, False, "1"),
    "Lambda_alpha": (0.0, 1e6, False, "1"), "D_star": (0.0, math.inf, True, "J/kg"),
    "omega0": (0.0, 1.0, False, "1"),
}


def check_material(m: Material) -> str | None:
    """None when every parameter of ``m`` is a number in :data:`PARAM_RANGES`, else a message
    naming the parameter, its unit and its allowed range.

    >>> check_material(get_material("Cu-OFHC", Y0=-1.0))
    "material 'Cu-OFHC': Y0 = -1.0 Pa is out of range, allowed (0, 1e+30]"
    """
    for key, (lo, hi, lo_open, unit) in PARAM_RANGES.items():
        v = getattr(m, key)
        ok = (isinstance(v, (int, float)) and not isinstance(v, bool) and not math.isnan(v)
              and (v > lo if lo_open else v >= lo) and v <= hi
              and (math.isfinite(v) or hi == math.inf))
        if not ok:
            return (f"material {m.name!r}: {key} = {v!r} {unit} is out of range, allowed "
                    f"{'(' if lo_open else '['}{lo:g}, {hi:g}]")
    if m.nu >= 0.5 or m.nu <= -1.0:
        return f"material {m.name!r}: G = {m.G:g} Pa and K = rho0 c0^2 give Poisson's ratio {m.nu:g}"
    return None


def get_material(name: str | Material, **overrides: Any) -> Material:
    """Look a card up by name, optionally overriding parameters.

    Examples
    --------
    >>> round(get_material("Cu-OFHC").HEL / 1e9, 3)
    0.254
    """
    if isinstance(name, Material):
        base = name
    else:
        try:
            base = MATERIALS[name]
        except KeyError:
            raise ValueError(
                f"unknown material {name!r}: choose one of {', '.join(MATERIALS)}"
            ) from None
    return base.with_overrides(**overrides) if overrides else base


def material_table(materials: list[Material]) -> npt.NDArray[np.float64]:
    """Pack cards into a ``(n_materials, N_PARAM)`` array in :data:`PARAM_NAMES` order."""
    tab = np.empty((len(materials), N_PARAM))
    for i, m in enumerate(materials):
        for j, name in enumerate(PARAM_NAMES):
            val = getattr(m, name)
            tab[i, j] = 1e300 if math.isinf(val) else val
    return tab
