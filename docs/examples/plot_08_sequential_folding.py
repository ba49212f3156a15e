"""
Sequential folding (swelling kinetics)
======================================

A clamped polymer beam with gel hinges of two thicknesses, quenched from 300 to 284 K: the
solvent reaches a gel of depth d in a time of order d^2/D*, so the thin hinges fold first and
the thick one after; at the end every hinge stands at 90 degrees and the free end rests on
the clamped portion (contact on). Time is in units of l^2/D (``docs/kinetics.md``).

``hydrofold run sequential-folding --out DIR`` runs the full size; this page runs ``--smoke``.
"""

# %%
# The run file
# ------------
# A time schedule (``[schedule] parameter = "time"``) with a temperature history.
from hydrofold.run import examples

from gallery_helpers import run_example, show

print(examples()["sequential-folding"].read_text())

# %%
# The run
# -------
# At smoke size: a coarse mesh, the same materials and schedule. The fold angle of every hinge
# at every output time is in the summary's ``measures``.
summary = run_example("sequential-folding")
print(summary.message)
for entry in summary.data["measures"][::3]:
    angles = ", ".join(f"{a:5.1f}" for a in entry["hinge_angles_deg"])
    print(f"t = {entry['time']:7.3f}  T = {entry['temperature']:5.1f} K  hinges {angles} deg")

# %%
# The measures against time
# -------------------------
# ``DIR/measures.png``: the measures the run file chose (``[output] measures``).
show(summary.out_dir / "measures.png")

# %%
# The frames
# ----------
# Frames are labelled with the time and the temperature.
frames = [summary.out_dir / f for f in summary.data["frames"]]
show(*frames[4::4])
