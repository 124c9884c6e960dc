"""Verification of the uniaxial plate impact of section 3.3 (Figs. 3.2-3.3) with resolution.

Al 2024-T4 onto Cu OFHC at 450 and 100 m/s. For each impact velocity the scene of
``meshless_plugin/impact/scenes`` is run with 3, 5, 7 ... particles across the 0.02 cm section
(the spacing along the bar follows), and the script prints

* the impedance-matching reference: particle velocity ``u_p`` from the two Hugoniots
  ``rho0 (c + S1 u) u``, stress ``rho0_Cu (c + S1 u_p) u_p``, free-surface velocity ``2 u_p``,
  elastic precursor ``2 HEL / (rho0 c_L)`` and arrival times ``L / c_L``, ``L / U_s``;
* per resolution: the gauge stress plateau (2 mm into the target), the back-surface velocity
  peak and plateau, the shock arrival time at the back surface (half of the peak), the precursor
  arrival (first ``v > 0.5 * 2 u_HEL``) and their deviations from the reference.

Run::

    ./setup.sh -- python comparisons/impact/plate_impact_verification.py [--across 3 5 7]
        [--velocities 450 100] [--flyer-length 6e-3]

Outputs (JSON, CSV, PNG) go to ``comparisons/out/impact/plate_impact/``.
"""

from __future__ import annotations

import argparse
import copy
import json
import os

import numpy as np
from scipy.optimize import brentq

from meshless_plugin.impact.materials import get_material
from meshless_plugin.impact.probes import plateau
from meshless_plugin.impact.scene import SCENE_DIR, load_scene, run_impact_scene

OUT = os.path.join("comparisons", "out", "impact", "plate_impact")


def impedance_match(V: float) -> dict[str, float]:
    """Hydrodynamic impedance matching of Al 2024-T4 onto Cu OFHC at impact velocity ``V``."""
    al, cu = get_material("Al2024-T4"), get_material("Cu-OFHC")

    def mismatch(u: float) -> float:
        return al.rho0 * (al.c0 + al.S1 * (V - u)) * (V - u) - cu.rho0 * (cu.c0 + cu.S1 * u) * u

    u = brentq(mismatch, 0.0, V)
    Us = cu.c0 + cu.S1 * u
    L = 10e-3
    return {"u_p": u, "stress": cu.rho0 * Us * u, "u_fs": 2 * u, "U_s": Us,
            "u_fs_precursor": 2 * cu.HEL / (cu.rho0 * cu.c_L), "t_precursor": L / cu.c_L,
            "t_shock": L / Us, "HEL": cu.HEL}


def measure(res: dict) -> dict[str, float]:
    p = res["probes"]
    t = np.array(p["t"])
    v = np.array(p["back_surface_velocity"])
    s = np.array(p["gauge_x2mm_stress"])
    bs = plateau(t, v)
    gs = plateau(t, s)
    return {"gauge_plateau": gs["plateau"], "gauge_peak": gs["peak"], "back_peak": bs["peak"],
            "back_plateau": bs["plateau"], "t_shock": bs["arrival"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--across", type=int, nargs="+", default=[3, 5, 7])
    ap.add_argument("--velocities", type=float, nargs="+", default=[450.0, 100.0])
    ap.add_argument("--flyer-length", type=float, default=2e-3,
                    help="flyer length [m]; the thesis uses 2e-3, 6e-3 gives a longer plateau")
    a = ap.parse_args()
    os.makedirs(OUT, exist_ok=True)
    summary = {}
    for V in a.velocities:
        fname = "plate_impact_al_cu_450.toml" if V >= 300 else "plate_impact_al_cu_100.toml"
        base = load_scene(os.path.join(SCENE_DIR, fname))
        ref = impedance_match(V)
        print(f"\n== Al 2024-T4 -> Cu OFHC at {V:.0f} m/s; impedance matching: u_p = "
              f"{ref['u_p']:.1f} m/s, stress = {ref['stress'] / 1e9:.3f} GPa, 2 u_p = "
              f"{ref['u_fs']:.1f} m/s, precursor {ref['u_fs_precursor']:.1f} m/s (HEL "
              f"{ref['HEL'] / 1e9:.3f} GPa), t_shock(L/U_s) = {ref['t_shock'] * 1e6:.3f} us, "
              f"t_precursor(L/c_L) = {ref['t_precursor'] * 1e6:.3f} us", flush=True)
        print(f"{'across':>6} {'n':>7} {'gauge GPa':>10} {'dev':>7} {'back peak':>10} "
              f"{'back plat':>10} {'dev':>7} {'t_shock us':>10} {'dev':>7} {'prec. t us':>10}"
              f" {'run s':>7}")
        rows = []
        traces = []
        for n in a.across:
            sc = copy.deepcopy(base)
            for b in sc["bodies"]:
                b["particles_across"] = n
            sc["name"] = f"{sc['name']}_n{n}"
            if a.flyer_length != 2e-3:
                sc["bodies"][0]["lo"][0] = -a.flyer_length
                sc["t_end"] = max(sc["t_end"], 3.6e-6 if V >= 300 else 3.8e-6)
                sc["name"] += f"_flyer{a.flyer_length * 1e3:g}mm"
            sc["output"] = {"dir": OUT, "progress": False, "png": False}
            sc["bodies"][0]["velocity"][0] = V
            res = run_impact_scene(sc, os.path.join(OUT, f"{sc['name']}.json"))
            m = measure(res)
            p = res["probes"]
            t, v = np.array(p["t"]), np.array(p["back_surface_velocity"])
            i_pre = np.argmax(v >= 0.5 * ref["u_fs_precursor"])
            m["t_precursor"] = float(t[i_pre])
            m.update(n_across=n, n_particles=res["n_particles"], run_s=res["performance"]["run_s"],
                     energy_drift=res["energy"]["max_rel_drift"])
            rows.append(m)
            traces.append((n, t, v, np.array(p["gauge_x2mm_stress"])))
            print(f"{n:6d} {res['n_particles']:7d} {m['gauge_plateau'] / 1e9:10.3f} "
                  f"{m['gauge_plateau'] / ref['stress'] - 1:+7.2%} {m['back_peak']:10.1f} "
                  f"{m['back_plateau']:10.1f} {m['back_plateau'] / ref['u_fs'] - 1:+7.2%} "
                  f"{m['t_shock'] * 1e6:10.3f} {m['t_shock'] / ref['t_shock'] - 1:+7.2%} "
                  f"{m['t_precursor'] * 1e6:10.3f} {m['run_s']:7.1f}", flush=True)
        summary[f"{V:.0f}"] = {"reference": ref, "runs": rows}
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(2, 1, figsize=(7, 6.5))
            for n, t, v, s in traces:
                ax[0].plot(t * 1e6, v, label=f"{n} across")
                ax[1].plot(t * 1e6, s / 1e9, label=f"{n} across")
            ax[0].axhline(ref["u_fs"], ls="--", c="k", lw=0.8, label="2 u_p (impedance match)")
            ax[1].axhline(ref["stress"] / 1e9, ls="--", c="k", lw=0.8)
            ax[0].set_ylabel("back-surface velocity [m/s]")
            ax[1].set_ylabel("stress at 2 mm [GPa]")
            ax[1].set_xlabel("t [us]")
            ax[0].legend(fontsize=8)
            ax[0].set_title(f"Al 2024-T4 -> Cu OFHC, {V:.0f} m/s")
            fig.tight_layout()
            tag = "" if a.flyer_length == 2e-3 else f"_flyer{a.flyer_length * 1e3:g}mm"
            fig.savefig(os.path.join(OUT, f"convergence_{V:.0f}{tag}.png"), dpi=110)
            plt.close(fig)
        except ImportError:
            pass
    tag = "" if a.flyer_length == 2e-3 else f"_flyer{a.flyer_length * 1e3:g}mm"
    with open(os.path.join(OUT, f"verification{tag}.json"), "w") as f:
        json.dump(summary, f, indent=1)


if __name__ == "__main__":
    main()
