"""Material cards and the Mie-Gruneisen EOS (3.28)-(3.29)."""

import numpy as np
import pytest

from meshless_plugin.impact.eos import mie_gruneisen_pressure
from meshless_plugin.impact.materials import MATERIALS, get_material


def test_copper_hel_matches_section_3_3():
    """(1 - nu)/(1 - 2 nu) Y0 = 0.254 GPa for Cu OFHC (Tables 3.7-3.8)."""
    assert get_material("Cu-OFHC").HEL == pytest.approx(0.254e9, rel=5e-3)


@pytest.mark.parametrize("name", ["Al2024-T4", "Cu-OFHC", "Al6082-T6", "PMMA"])
def test_mie_gruneisen_is_on_the_hugoniot(name):
    """With the Hugoniot energy E_H = p_H (1 - rho0/rho) / 2, Eq. (3.28) returns the Hugoniot
    pressure p_H = rho0 U u, U = c + S1 u, to second order in mu."""
    m = get_material(name)
    u = np.array([20.0, 100.0, 200.0])
    U = m.c0 + m.S1 * u
    rho = m.rho0 * U / (U - u)
    pH = m.rho0 * U * u
    eH = 0.5 * pH * (1.0 / m.rho0 - 1.0 / rho)
    p = mie_gruneisen_pressure(m, rho, eH)
    mu = rho / m.rho0 - 1
    assert np.all(np.abs(p / pH - 1.0) < 2.0 * mu**2 + 1e-12)


def test_eos_tension_branch_is_linear():
    cu = get_material("Cu-OFHC")
    rho = cu.rho0 * np.array([0.99, 0.995])
    p = mie_gruneisen_pressure(cu, rho, 0.0)
    assert np.allclose(p, cu.rho0 * cu.c0**2 * (rho / cu.rho0 - 1))


def test_overrides_reject_unknown_parameter():
    with pytest.raises(ValueError, match="colour"):
        get_material("Ti", colour=1.0)
    assert get_material("Ti", Y0=1e9).Y0 == 1e9
    assert set(MATERIALS) >= {"Al2024-T4", "Al6082-T6", "Cu-OFHC", "PMMA", "Ti"}
