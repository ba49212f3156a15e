"""
Box (Fig. 4)
============

A cross of six polymer squares joined by gel fold lines (3D, contact on): on cooling the
walls fold up by 90 degrees and the lid closes the box.

``hydrofold run box --out DIR`` runs the full size; this page runs ``--smoke``.
"""

# %%
# The run file
# ------------
# The bundled run file (``hydrofold examples --copy DIR box`` writes an editable copy).
from hydrofold import viz
from hydrofold.run import examples

from gallery_helpers import picture_path, run_example, show

print(examples()["box"].read_text())

# %%
# The run
# -------
# At smoke size: a coarse mesh, the same materials and schedule. The measures are those of
# :func:`hydrofold.analysis.shapes.measure` at the last temperature.
summary = run_example("box")
print(summary.message)
final = summary.data["final_measures"] or {}
for key in ['wall_angles_deg', 'lid_angle_deg', 'min_surface_distance']:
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
# The animation
# -------------
# ``DIR/folding.gif``: about 3 s, with frames between the output temperatures interpolated
# from the converged steps.
show(summary.out_dir / "folding.gif")
