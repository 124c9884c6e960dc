# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: light
# ---

# # Uniaxial plate impact with total-Lagrangian SPH
#
# An Al 2024-T4 flyer (0.2 cm long) hits a Cu OFHC target (1.0 cm long) at 450 m/s: the set-up of
# section 3.3 of the thesis (Fig. 3.2), with bars of 0.02 x 0.02 cm cross-section and symmetry
# planes on the sides, so that the waves are one-dimensional (uniaxial strain).
#
# The scheme is total-Lagrangian SPH with corrected kernel gradients (2.36)-(2.38): the
# deformation gradient (2.45) gives the density (2.44), the momentum equation is the conservative
# form (2.50), the energy equation (2.52) conserves the total energy (2.53)-(2.54), the
# Mie-Gruneisen EOS (3.28) gives the pressure and the von Mises radial return (3.42)-(3.45) the
# deviator, with the Jaumann rate (3.33). Shocks are captured by the artificial viscosity
# (2.58)-(2.61); the bodies touch through frictionless contact that opens under tension (3.72).
#
# Impedance matching predicts a particle velocity of about 136 m/s and 5.03 GPa in the copper;
# the back surface of the target jumps to about 2 u_p after the elastic precursor of the copper
# HEL, (1 - nu)/(1 - 2 nu) Y0 = 0.254 GPa. This demo runs a coarse version (3 particles across)
# in well under a minute; `comparisons/impact/plate_impact_verification.py` does the
# resolution study.

# +
import os

from meshless_plugin.impact.scene import SCENE_DIR, load_scene, run_impact_scene

scene = load_scene(os.path.join(SCENE_DIR, "plate_impact_al_cu_450.toml"))
for body in scene["bodies"]:
    body["particles_across"] = 3
scene["output"] = {"dir": "out_plate_impact", "progress": False, "png": True, "vtu_every": 200,
                   "snapshots": [1.0e-6]}
result = run_impact_scene(scene, "out_plate_impact/plate_impact.json")
# -

# The JSON holds the probe histories (`probes`) and their plateaus (`summary`):

# +
s = result["summary"]
print(f"gauge stress plateau {s['gauge_x2mm_stress']['plateau'] / 1e9:.2f} GPa, "
      f"back-surface peak {s['back_surface_velocity']['peak']:.0f} m/s at "
      f"{s['back_surface_velocity']['arrival'] * 1e6:.2f} us, "
      f"energy drift {result['energy']['max_rel_drift']:.2%}")
# -

# `out_plate_impact/` also holds the CSV of the probes, PNG plots of the histories and a field
# snapshot, and a VTU/PVD particle series for ParaView or pyvista:

# +
try:
    import pyvista

    if result["files"]["vtu"]:  # written by rank 0 only
        print(pyvista.read(result["files"]["vtu"][-1]))
except ImportError:
    pass
# -
