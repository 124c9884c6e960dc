"""Measurements behind the axisymmetry section of docs/reports/impact.md. Run::

    ./setup.sh -- python comparisons/impact/axisymmetric_checks.py

1. Energy drift and axial momentum over an elastic impact and rebound of Al discs (100 m/s,
   flyer 0.5 mm, target 1 mm, dx = 0.1 mm, to 0.6 us) against the disc radius, with and
   without the partner terms of the axis images.
2. Wide elastic plates (20 m/s): gauge 1 mm into the target, r <= 1.5 mm, against impedance
   matching, axisymmetric and plane strain.
3. Copper plates at 100 m/s (the lattice of the shipped scenes) at t = 2 us: the axial stress
   and the radial velocity of the rows next to the axis, with and without the correction, and
   in plane strain.
"""

from __future__ import annotations

import numpy as np

from meshless_plugin.impact import LeapfrogIntegrator, TLSPHScheme, create_box_body, get_material

AL = get_material("Al2024-T4", Y0=1e30)


def plates(mat, v0, axisym, L_fl, L_tg, R, dx, correction=True, **opts):
    bodies = [create_box_body("flyer", mat, [-L_fl, 0.0], [0.0, R], dx, [v0, 0.0]),
              create_box_body("target", mat, [0.0, 0.0], [L_tg, R], dx)]
    sc = TLSPHScheme(axisymmetric=axisym, **opts)
    sc.setup(bodies, 2, [(1, 0.0)])
    if axisym and not correction:
        sc._axis_partner_terms = lambda: None
    return sc


def energy_vs_radius() -> None:
    print("1. energy drift, elastic Al discs")
    for R in (1e-3, 2e-3, 4e-3):
        for corr in (True, False):
            sc = plates(AL, 100.0, True, 0.5e-3, 1e-3, R, 1e-4, corr)
            st = sc.state
            it = LeapfrogIntegrator(sc)
            P0 = np.sum(st.m * st.v[:, 0])
            drift = it.run_until(0.6e-6)
            print(f"   R/dx = {R / 1e-4:3.0f} correction = {corr!s:5}: drift {drift:.3%}, "
                  f"axial momentum {np.sum(st.m * st.v[:, 0]) / P0 - 1:+.1e}")


def wide_plates() -> None:
    print("2. wide elastic plates, 20 m/s")
    v0, c = 20.0, AL.c_L
    t0, t1 = 1.8e-3 / c, 3.4e-3 / c
    for axisym in (True, False):
        sc = plates(AL, v0, axisym, 1.5e-3, 4e-3, 5e-3, 1e-4)
        st = sc.state
        it = LeapfrogIntegrator(sc)
        sel = (np.abs(st.X[:, 0] - 1.05e-3) < 0.6e-4) & (st.X[:, 1] < 1.5e-3)
        s, vz, vr = [], [], []
        while st.t < t1:
            it.step()
            if st.t > t0:
                s.append(-st.sigma[sel, 0, 0].mean())
                vz.append(st.v[sel, 0].mean())
                vr.append(np.abs(st.v[sel, 1]).max())
        print(f"   axisymmetric = {axisym!s:5} (n = {st.n}): sigma / (rho c_L v0/2) = "
              f"{np.mean(s) / (AL.rho0 * c * v0 / 2):.3f}, v_z / (v0/2) = "
              f"{np.mean(vz) / (v0 / 2):.3f}, max |v_r| / v0 = {np.max(vr) / v0:.3f}")


def copper_axis() -> None:
    print("3. copper plates 100 m/s at t = 2 us, gauge plane z = 5 mm")
    cu, dx = get_material("Cu-3.4.3"), 0.25e-3
    for axisym, corr in ((True, True), (True, False), (False, True)):
        bodies = [create_box_body("flyer", cu, [-4e-3, 0], [0, 10e-3], dx, [100.0, 0]),
                  create_box_body("target", cu, [0, 0], [10e-3, 15e-3], dx)]
        sc = TLSPHScheme(h_factor=1.2, axisymmetric=axisym)
        sc.setup(bodies, 2, [(1, 0.0)])
        if axisym and not corr:
            sc._axis_partner_terms = lambda: None
        st = sc.state
        it = LeapfrogIntegrator(sc)
        while st.t < 2.0e-6:
            it.step()
        sel = np.flatnonzero((st.body == 1) & (np.abs(st.X[:, 0] - 5e-3) < 0.6 * dx))
        o = sel[np.argsort(st.X[sel, 1])]
        rows = [o[st.X[o, 1] < (k + 1) * dx][-1] for k in range(3)] + [o[int(3e-3 / dx)]]
        sxx = ", ".join(f"{-st.sigma[i, 0, 0] / 1e9:.3f}" for i in rows)
        vr = ", ".join(f"{st.v[i, 1]:+.2f}" for i in rows)
        print(f"   axisymmetric = {axisym!s:5} correction = {corr!s:5}: -sigma_zz [GPa] at "
              f"r = 0.5, 1.5, 2.5 dx and 3 mm: {sxx}; v_r [m/s]: {vr}")


if __name__ == "__main__":
    energy_vs_radius()
    wide_plates()
    copper_axis()
