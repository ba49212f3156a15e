"""
Heart in time (swelling kinetics)
=================================

The heart of Fig. 1b cooled at 2 K per unit time: the ramp (8 time units) is comparable to the
gel layer's diffusion time h^2/D* ~ 6, so its ends roll up behind the equilibrium path and
catch up after the ramp (``docs/kinetics.md`` compares three rates).

``hydrofold run heart-kinetics --out DIR`` runs the full size; this page runs ``--smoke``.
"""

# %%
# The run file
# ------------
# A ramp (``ramp_rate`` with ``ramp_temperatures``) and the equilibrium path for comparison
# (``[kinetics] equilibrium_reference``).
from hydrofold.run import examples

from gallery_helpers import run_example, show

print(examples()["heart-kinetics"].read_text())

# %%
# The run
# -------
summary = run_example("heart-kinetics")
print(summary.message)
equilibrium = {m["temperature"]: m for m in summary.data["equilibrium_measures"]}
for entry in summary.data["measures"]:
    eq = equilibrium.get(entry["temperature"], {})
    print(f"t = {entry['time']:5.1f}  T = {entry['temperature']:5.1f} K  end rotation "
          f"{entry['end_rotation_deg']:6.1f} deg (equilibrium "
          f"{eq.get('end_rotation_deg', float('nan')):6.1f})")

# %%
# Where it lags the equilibrium path
# ----------------------------------
# ``DIR/measures.png``: the kinetic run (solid) and the equilibrium path at the same
# temperatures (dashed).
show(summary.out_dir / "measures.png")
