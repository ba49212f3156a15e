"""
Hinged square (Fig. 3)
======================

A polymer beam with three gel hinges, clamped at one end: each hinge folds by 90 degrees
and the free end lands on the clamped portion, closing a square (contact on).

``hydrofold run hinged-square --out DIR`` runs the full size; this page runs ``--smoke``.
"""

# %%
# The run file
# ------------
# The bundled run file (``hydrofold examples --copy DIR hinged-square`` writes an editable copy).
from hydrofold import viz
from hydrofold.run import examples

from gallery_helpers import picture_path, run_example, show

print(examples()["hinged-square"].read_text())

# %%
# The run
# -------
# At smoke size: a coarse mesh, the same materials and schedule. The measures are those of
# :func:`hydrofold.analysis.shapes.measure` at the last temperature.
summary = run_example("hinged-square")
print(summary.message)
final = summary.data["final_measures"] or {}
for key in ['hinge_angles_deg', 'closure_gap_relative']:
    if key in final:
        print(f"{key} = {final[key]}")

# %%
# The folded shape
# ----------------
# The last frame the run drew (``DIR/frames/``).
frames = [summary.out_dir / f for f in summary.data["frames"]]
show(frames[-1])

# %%
# Every output temperature, on one set of axes
# --------------------------------------------
# The frames share the view box and the colour scale of the whole run, so they compare
# directly and the animation does not zoom.
show(*frames[:-1])

# %%
# Coloured by a field
# -------------------
# :func:`hydrofold.viz.plot_result` redraws the run without recomputing (as
# ``hydrofold plot DIR --field polymer_fraction`` does), here coloured by the polymer fraction of the gel hinges (it falls where the gel swells), on the
# view box and the colour scale of the whole run.
picture = picture_path("hinged-square-polymer_fraction.png")
viz.plot_result(summary.out_dir, field="polymer_fraction", step=-1, path=picture)
show(picture)

# %%
# The animation
# -------------
# ``DIR/folding.gif``: about 3 s, with frames between the output temperatures interpolated
# from the converged steps.
show(summary.out_dir / "folding.gif")
