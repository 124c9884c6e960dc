"""Extreme cases: a 2 km/s plate impact and a 30 % perturbed particle layout.

Both use the Al 2024-T4 -> Cu OFHC scene of section 3.3. The script reports whether the run
reached its end time, whether any field went non-finite, the largest particle speed relative to
the impact velocity, the range of ``det F`` (tensile-instability blow-up shows as ``det F`` far
from 1 or negative), particles that left the bodies' envelope (more than two spacings outside the
box swept by the bars) and the energy drift. Run::

    ./setup.sh -- python comparisons/impact/extreme_cases.py [--across 3]
"""

from __future__ import annotations

import argparse
import copy
import json
import os

import numpy as np

from meshless_plugin.impact import LeapfrogIntegrator, TLSPHScheme
from meshless_plugin.impact.scene import SCENE_DIR, _make_body, load_scene

OUT = os.path.join("comparisons", "out", "impact", "extreme")


def run_case(name: str, scene: dict) -> dict:
    dim = scene["dim"]
    bodies = [_make_body(b, i, dim) for i, b in enumerate(scene["bodies"])]
    sc = TLSPHScheme(**scene.get("scheme", {}))
    planes = [(int(a), float(c)) for a, c in scene["symmetry"]["planes"]]
    st = sc.setup(bodies, dim, planes)
    it = LeapfrogIntegrator(sc)
    E0 = it.energy().total
    V = max(float(np.abs(b.velocity).max()) for b in bodies)
    lo = st.X.min(axis=0)
    hi = st.X.max(axis=0)
    status = "ok"
    drift = 0.0
    vmax = 0.0
    try:
        while st.t < scene["t_end"]:
            it.step()
            if st.step % 20 == 0:
                it.check_finite()
                drift = max(drift, abs(it.energy().total - E0) / E0)
                vmax = max(vmax, float(np.abs(st.v).max()))
    except RuntimeError as err:
        status = f"non-finite: {err}"
    x = st.X + st.u
    dx = min(b.spacing for b in bodies)
    # the bars move along x: allow the axial travel, check the lateral envelope strictly
    lat = np.abs(x[:, 1:dim] - np.clip(x[:, 1:dim], lo[1:dim], hi[1:dim])).max(axis=1)
    ax_lo = lo[0] - 2 * dx - V * st.t * 1.5
    ax_hi = hi[0] + 2 * dx + V * st.t * 1.5
    escaped = int(np.count_nonzero((lat > 2 * dx) | (x[:, 0] < ax_lo) | (x[:, 0] > ax_hi)))
    J = np.linalg.det(st.F)
    res = {"case": name, "status": status, "t": st.t, "steps": st.step, "n": st.n,
           "v_max_over_V": vmax / V, "detF_min": float(J.min()), "detF_max": float(J.max()),
           "escaped": escaped, "energy_drift": drift,
           "eps_p_max": float(st.eps_p.max())}
    print(json.dumps(res), flush=True)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--across", type=int, default=3)
    a = ap.parse_args()
    os.makedirs(OUT, exist_ok=True)
    base = load_scene(os.path.join(SCENE_DIR, "plate_impact_al_cu_450.toml"))
    for b in base["bodies"]:
        b["particles_across"] = a.across
    fast = copy.deepcopy(base)
    fast["bodies"][0]["velocity"][0] = 2000.0
    fast["t_end"] = 3.0e-6
    pert = copy.deepcopy(base)
    for i, b in enumerate(pert["bodies"]):
        b["perturbation"] = 0.3
        b["seed"] = 11 + i
    out = [run_case("impact_2000_m_s", fast), run_case("perturbed_30_percent_450_m_s", pert)]
    with open(os.path.join(OUT, "extreme.json"), "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
