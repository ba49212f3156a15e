"""
Design chart of a gel hinge (sweep)
===================================

The fold angle of one gel hinge of the hinged square (Fig. 3) against the hinge width and the
final temperature: a ``[sweep]`` table over two run-file keys, each case a run in its own
folder, run on Dask (``hydrofold sweep sweep-hinge --out DIR``). The 90 degree contour is the
hinge that closes a square.

This page runs ``--smoke``: the first and last value of each swept key (4 coarse cases).
"""

# %%
# The run file
# ------------
from hydrofold.run import examples
from hydrofold.run.sweep import sweep

from gallery_helpers import picture_path, show

print(examples()["sweep-hinge"].read_text())

# %%
# The sweep
# ---------
# Two worker processes of a local Dask cluster; ``DIR/sweep.csv`` has one row per case.
result = sweep("sweep-hinge", picture_path("sweep-hinge"), workers=2, smoke=True)
failed = [case for case in result.cases if case.status != "completed"]
if failed:
    raise RuntimeError(f"{len(failed)} cases failed: {failed[0].message}")
print((result.out_dir / "sweep.csv").read_text())

# %%
# The chart
# ---------
# ``DIR/map.png``: the fold angle over hinge width and temperature, with contours.
show(result.out_dir / "map.png")
