"""Pseudo-arc-length continuation (``solvers/arclength.py``) against closed forms: a shallow
von Mises truss through its snap-through, and a free gel cube at mu = 0 through its volume
phase transition (the turning points of ``hydrofold swell``'s bistable range)."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

from hydrofold.errors import ConfigError, ConvergenceError
from hydrofold.materials import PNIPAMGel
from hydrofold.materials.swelling_equilibria import bistable_range, free_swelling_stretches
from hydrofold.mesh import box
from hydrofold.model import Clamp, Model
from hydrofold.analysis.shapes import measure
from hydrofold.run import (RunFileError, build_structure, config_from_dict, load_config,
                           newton_options, resolve_run_file, run, schedule)
from hydrofold.solvers import (ContinuationOptions, ContinuationState, NewtonOptions, Schedule,
                               simulate)
from hydrofold.solvers.arclength import ArcLengthOptions, PathFunctions, arclength

# ---------------------------------------------------------------------------------------------
# von Mises truss: two bars from (-L, 0) and (L, 0) to an apex at (0, H), the apex free
# (2 unknowns), a vertical load lam * P0 downwards. Bar energy k/2 (l - l0)^2 with k = EA/l0
# (the length-based strain). Closed form along the symmetric path, apex height h:
#   P(h) = 2 k (l0 - l) h / l,  l = sqrt(L^2 + h^2);
# dP/dh = 0 where l^3 = l0 L^2: limit loads +-P_max at h = +-h_c.

L, H, K_BAR = 1.0, 0.2, 1.0
L0 = math.hypot(L, H)
L_C = (L0 * L * L) ** (1.0 / 3.0)
H_C = math.sqrt(L_C**2 - L**2)
P_MAX = 2.0 * K_BAR * (L0 - L_C) * H_C / L_C


def _load(h):
    l = math.hypot(L, h)
    return 2.0 * K_BAR * (L0 - l) * h / l


def _truss(p0=P_MAX):
    supports = np.array([[-L, 0.0], [L, 0.0]])
    apex = np.array([0.0, H])

    def parts(x):
        g, Kt, e = np.zeros(2), np.zeros((2, 2)), 0.0
        for s in supports:
            d = apex + x - s
            l = float(np.linalg.norm(d))
            n = np.outer(d, d) / l**2
            e += 0.5 * K_BAR * (l - L0) ** 2
            g += K_BAR * (l - L0) * d / l
            Kt += K_BAR * (n + (l - L0) / l * (np.eye(2) - n))
        return e, g, Kt

    force = np.array([0.0, -p0])

    def residual(x, lam):
        return parts(x)[1] - lam * force

    def residual_and_tangent(x, lam, storage):
        _, g, Kt = parts(x)
        Km = sp.csr_matrix(Kt if storage == "full" else np.triu(Kt))
        return g - lam * force, Km

    return PathFunctions(residual_and_tangent, residual, lambda x, lam: -force,
                         lambda x, lam: parts(x)[0] - lam * float(force @ x),
                         lambda x, lam, x1, lam1: 1.0, lambda x, lam, adapted: None, 2)


def test_von_mises_truss_snaps_through_along_its_closed_form():
    fns = _truss()
    stop, out = 1.5, 0.5
    state = ContinuationState.start(np.zeros(2), 0.0, stop, (out,))
    steps = list(arclength(fns, state, 0.0, stop, (out, stop), NewtonOptions(),
                           ArcLengthOptions(max_step=0.1), sizes=(0.05, 1e-5, 0.1)))
    values = np.array([s.record.value for s in steps])
    heights = np.array([H + s.state.x[1] for s in steps])
    # every point on the closed form (residual-converged equilibria of the symmetric path)
    for s, h in zip(steps, heights):
        assert abs(s.state.x[0]) < 1e-9
        assert s.record.value * P_MAX == pytest.approx(_load(h), abs=1e-9)
    # it went over: up to the limit load, through the flat state, down to -P_max, and back
    # up on the inverted branch to the stop
    low = int(np.argmin(values))
    assert values[:low].max() <= 1.0 + 1e-9 and values.min() >= -1.0 - 1e-9
    assert values[:low].max() > 1.0 - 1e-3 and values.min() < -1.0 + 1e-3
    assert heights.min() < -H and values[-1] == stop
    # the output landed on exactly on each of the three branches that cross it
    outs = [s for s in steps if s.record.output]
    assert [s.record.value for s in outs] == [out, out, out, stop]
    assert [H + s.state.x[1] > H_C for s in outs[:3]] == [True, False, False]
    assert -H_C < H + outs[1].state.x[1] < H_C  # the unstable branch
    # two limit points, at +-P_max, the heights between them unstable
    limits = [e for s in steps for e in s.events if e.kind == "limit point"]
    assert len(limits) == 2
    assert limits[0].value == pytest.approx(1.0, abs=2e-4)
    assert limits[1].value == pytest.approx(-1.0, abs=2e-4)
    for s, h in zip(steps, heights):
        if abs(abs(h) - H_C) > 1e-3:
            assert s.stability.stable == (abs(h) > H_C), h


# ---------------------------------------------------------------------------------------------
# A free gel cube in pure water (mu = 0) heated 300 -> 310 K: one hex8 with three symmetry
# planes is exactly homogeneous, so its path is the scalar free-swelling S-curve, whose
# turning points ``hydrofold swell`` reports as the bistable range.


def _gel_cube():
    gel = PNIPAMGel.pnipam(mu=0.0)
    mesh = box(1.0, 1.0, 1.0, 1, 1, 1, "hexahedron")
    return Model(mesh, {"all": gel}, [Clamp("left", (0,)), Clamp("front", (1,)),
                                      Clamp("bottom", (2,))])


def _cube_path(path="arclength", stop=310.0, state=None, on_step=None):
    sched = Schedule("temperature", 300.0, stop, outputs=(305.0,), path=path,
                     steps=ContinuationOptions(initial_step=0.5, max_step=0.5))
    return simulate(_gel_cube(), sched, NewtonOptions(rtol=1e-10, atol=1e-12),
                    state=state, on_step=on_step)


def test_gel_cube_follows_the_volume_phase_transition():
    res = _cube_path()
    mesh = res.potential.mesh
    corner = mesh.nodes_of("right")[0]
    lo, hi = bistable_range(0.0)
    limits = res.limit_points
    assert len(limits) == 2
    assert limits[0].value == pytest.approx(hi, rel=1e-4)
    assert limits[1].value == pytest.approx(lo, rel=1e-4)
    assert res.steps[-1].record.value == 310.0
    # 305 K lies in the bistable range: landed on three times, once on each branch, with the
    # three scalar equilibria (swollen, middle, collapsed), the middle one unstable
    at305 = [st for st in res.outputs if st.record.value == 305.0]
    expected = sorted(free_swelling_stretches(305.0, 0.0).stretch_from_reference(1.5),
                      reverse=True)
    assert len(at305) == 3
    for st, lam, stable in zip(at305, expected, (True, False, True)):
        assert 1.0 + st.displacement[corner, 0] == pytest.approx(lam, abs=1e-7)
        assert np.allclose(st.displacement, (lam - 1.0) * mesh.points, atol=1e-7)
        assert st.stability.stable is stable
        assert st.stability.eigenvalues  # computed at outputs
    # every point between the turning points (in path order) is unstable, every other stable
    first, second = (next(i for i, st in enumerate(res.steps) if lp in st.events)
                     for lp in limits)
    for i, st in enumerate(res.steps[1:], start=1):
        if i < first or i >= second:
            assert st.stability.stable, st.record.value
        elif first < i < second - 1:
            assert not st.stability.stable, st.record.value


def test_auto_switches_to_arc_length_where_plain_continuation_fails():
    # Newton held to a few iterations (and no snap allowance) cannot jump from the fold to
    # the collapsed branch (the snap a minimizer may take with a long step): the plain path
    # fails at the limit point,
    # and "auto" goes on from there by arc length
    # (the exact tangent throughout, the secant predictor and fixed growth: with the
    # projected tangent far from convergence, or the Hermite predictor's longer steps, a few
    # iterations may carry the state from the fold onto the collapsed branch, a jump a
    # minimizer is free to make)
    steps = ContinuationOptions(initial_step=0.5, max_step=0.5, min_step=0.01,
                                predictor="extrapolate", target_iterations=0)
    newton = NewtonOptions(rtol=1e-10, atol=1e-12, max_iterations=5, snap_iterations=0,
                           tangent="exact")
    sched = Schedule("temperature", 300.0, 306.5, path="auto", steps=steps)
    res = simulate(_gel_cube(), sched, newton)
    assert res.steps[-1].record.value == 306.5
    assert res.steps[1].continuation.path == "plain"
    assert res.steps[-1].continuation.path == "arclength"
    lo, hi = bistable_range(0.0)
    assert [lp.value for lp in res.limit_points] == pytest.approx([hi, lo], rel=1e-4)
    with pytest.raises(ConvergenceError, match="fell below the minimum"):
        simulate(_gel_cube(), replace(sched, path="plain"), newton)


def test_plain_continuation_reports_the_fold_it_snaps_over_between_outputs(monkeypatch):
    """Heated past its volume phase transition by plain continuation (0.5 K steps, outputs at
    305 and 310 K), the cube's Newton solve jumps from the swollen branch to the collapsed one
    between 305.5 and 306 K: the step is reported as a limit point, bisected to the fold of
    the closed form (305.805 K) within 1/64 of the step, with the last swollen state; the
    smooth path before it reports none, and the detection leaves the path as it was."""
    lo, hi = bistable_range(0.0)
    res = _cube_path(path="plain")
    assert res.steps[-1].record.value == 310.0 and res.outputs[1].record.value == 305.0
    limits = res.limit_points
    assert len(limits) == 1 and not res.bifurcations
    fold = limits[0]
    a, b = fold.between
    assert a < hi < b and b - a == 0.5  # between two steps, no output there
    assert fold.value == pytest.approx(hi, abs=0.5 / 64)
    k = next(i for i, st in enumerate(res.steps) if fold in st.events)
    assert res.steps[k].record.value == b and res.steps[k - 1].record.value == a
    swollen = res.steps[k - 1].displacement[_corner(res)]
    collapsed = res.steps[k].displacement[_corner(res)]
    assert collapsed[0] < swollen[0] - 0.2  # it snapped: the cube shrank at once
    # the state it keeps is the swollen branch's, between the step's start and the fold
    assert _corner_stretch(res, fold.x) < 1.0 + swollen[0] + 1e-12
    assert _corner_stretch(res, fold.x) > 1.0 + collapsed[0] + 0.2
    quiet = _cube_path(path="plain", stop=305.5)  # up to the last swollen state
    assert quiet.limit_points == []
    monkeypatch.setattr("hydrofold.solvers.driver._trend", lambda *a, **k: None)
    blind = _cube_path(path="plain")
    assert blind.limit_points == []
    assert [st.record.value for st in blind.steps] == [st.record.value for st in res.steps]
    assert np.array_equal(blind.displacement, res.displacement)


def _corner(res):
    return res.potential.mesh.nodes_of("right")[0]


def _corner_stretch(res, x):
    u = res.potential.full_vector(x, 1.0).reshape(-1, 3)
    return 1.0 + u[_corner(res), 0]


def test_arc_length_state_round_trips_and_resumes_the_same_path():
    full = _cube_path(stop=306.0)
    kept = []
    with pytest.raises(_Stop):
        _cube_path(stop=306.0, on_step=lambda st: _stop_after(kept, st, 12))
    state = ContinuationState.from_arrays(kept[-1].continuation.to_arrays())
    assert state.path == "arclength" and state.tangent is not None
    assert np.array_equal(state.tangent, kept[-1].continuation.tangent)
    rest = _cube_path(stop=306.0, state=state)
    a = [st.record.value for st in full.steps[13:]]
    b = [st.record.value for st in rest.steps]
    assert b == pytest.approx(a, rel=1e-12)
    # a checkpoint without the arc-length keys (written before them) reads as a plain path
    old = {k: v for k, v in full.steps[3].continuation.to_arrays().items()
           if k not in ("path", "tangent", "arc_weight")}
    plain = ContinuationState.from_arrays(old)
    assert plain.path == "plain" and plain.tangent is None and plain.arc_weight is None


class _Stop(Exception):
    pass


def _stop_after(kept, st, n):
    kept.append(st)
    if st.record.index >= n:
        raise _Stop


def test_schedule_path_is_validated():
    with pytest.raises(ConfigError, match="schedule.path"):
        Schedule(path="newton")


# ---------------------------------------------------------------------------------------------
# The run layer: ``[schedule] path`` and ``stability``, and what the summary says

BILAYER_RUN = """\
[structure]
builder = "bilayer"
n_length = 20
cell_type = "quad"

[schedule]
start = 300.0
stop = 299.0
outputs = [299.5]
initial_step = 0.25
path = "arclength"

[solver]
linear_solver = "superlu"
rtol = 1e-10
atol = 1e-13

[output]
frames = false
gif = false
"""


def test_run_file_switch_forces_arc_length_and_the_summary_reports_stability(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(BILAYER_RUN)
    result = run(path, tmp_path / "out")
    assert result.status == "completed", result.message
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    steps = summary["steps"]
    assert [s["value"] for s in steps if s["output"]] == [300.0, 299.5, 299.0]
    assert all(s.get("path") == "arclength" for s in steps[1:])
    for s in steps:
        assert s["stable"] is True  # a cooled bilayer curls stably
        if s["output"]:
            assert len(s["eigenvalues"]) == 4 and min(s["eigenvalues"]) > 0
            assert s["negative_eigenvalues"] == 0
    assert summary["limit_points"] == [] and summary["bifurcations"] == []
    # the same path as plain continuation, at the outputs
    plain = run(load_config(path, {"schedule.path": "plain"}), tmp_path / "plain")
    plain_summary = json.loads((tmp_path / "plain" / "summary.json").read_text())
    e_arc = [s["energy"] for s in steps if s["output"]]
    e_plain = [s["energy"] for s in plain_summary["steps"] if s["output"]]
    assert plain.status == "completed"
    assert e_arc == pytest.approx(e_plain, rel=1e-9)


def test_run_file_path_is_validated_in_one_line():
    with pytest.raises(RunFileError) as info:
        config_from_dict({"structure": {"builder": "bilayer"},
                          "schedule": {"path": "newton"}}, source="x.toml")
    assert info.value.field == "schedule.path"
    assert "\n" not in str(info.value) and "arclength" in str(info.value)


# ---------------------------------------------------------------------------------------------
# heart-gravity with four times the example's gravity: the lobes, held down, snap over at a
# limit point (281.0 K at smoke size, 281.2 K full) that plain continuation in temperature
# cannot follow (it snaps over it); the arc-length path turns back up to a second fold near
# 294.8 K and comes down again on the snapped-over branch. The stop (280.5 K) lies just below
# the first fold. Slow: 30-60 s at either size on a loaded 2-core machine.

HEART_OUTPUTS = [296.0, 292.0, 288.0, 285.0]


def _heart(smoke, stop, path="auto"):
    overrides = {"structure.gravity": 4 * 5e-5, "schedule.stop": stop, "schedule.path": path,
                 "schedule.outputs": HEART_OUTPUTS}
    cfg = load_config(resolve_run_file("heart-gravity"), overrides)
    structure = build_structure(cfg, smoke=smoke)
    return structure, schedule(cfg, structure), newton_options(cfg)


@pytest.mark.slow
@pytest.mark.parametrize("smoke", [True, False], ids=["smoke", "full"])
def test_heart_gravity_snaps_over_its_limit_point(smoke):
    stop = 280.5
    structure, sched, newton = _heart(smoke, stop, path="arclength")
    res = simulate(structure.model, sched, newton)
    assert res.steps[-1].record.value == stop
    assert res.steps[-1].continuation.path == "arclength"
    rotation = [measure(structure, st.displacement, False)["end_rotation_deg"]
                for st in res.steps]
    limits = res.limit_points
    assert len(limits) >= 2
    first, second = limits[0], limits[1]
    assert stop < first.value < 282.0 and second.value > first.value + 10.0
    k1 = next(i for i, st in enumerate(res.steps) if first in st.events)
    assert not res.steps[k1].stability.stable
    # plain continuation cannot follow the fold: its Newton solve snaps onto the far branch
    # (steps of today's step control reach it) and the snap is reported as a limit point
    # there, or (shorter steps) it fails right there
    try:
        plain = simulate(structure.model, replace(sched, path="plain"), newton)
    except ConvergenceError as exc:
        assert "fell below the minimum" in str(exc)
        assert exc.value == pytest.approx(first.value, abs=0.5)
    else:
        assert plain.limit_points
        assert plain.limit_points[0].value == pytest.approx(first.value, abs=0.5)
    # 288 K is landed on three times: before the snap, on the unstable branch, after it;
    # the lobes turn further each time, the first state stable, the middle one unstable
    at288 = [i for i, st in enumerate(res.steps) if st.record.output and st.record.value == 288.0]
    assert len(at288) == 3
    turns = [rotation[i] for i in at288]
    assert turns[0] < turns[1] < turns[2] and turns[2] > turns[0] + 90.0
    assert res.steps[at288[0]].stability.stable
    assert not res.steps[at288[1]].stability.stable
    assert rotation[-1] > rotation[k1] + 90.0
    for i in at288 + [len(res.steps) - 1]:
        shape = measure(structure, res.steps[i].displacement)
        assert not shape["intersecting"] and shape["min_surface_distance"] > 0
    # After the second fold the tips come down onto the stiff centre: where a new contact
    # pair switches on, the exact tangent (the barrier's unprojected Hessian included) can
    # drop two clearly negative eigenvalues at once (measured at smoke size, 280.5 K:
    # -4.6e-3 twice, from +3.9e-6 one step before, dense eigvalsh agreeing with the inertia),
    # and whether an output lands there depends on the path (the barrier stiffness adapts
    # between solves). So: every unstable state after the second fold comes with a reported
    # bifurcation after that fold.
    k2 = next(i for i, st in enumerate(res.steps) if second in st.events)
    after = [i for i in range(at288[2], len(res.steps))
             if res.steps[i].record.output and res.steps[i].record.value == 285.0]
    assert len(after) == 1
    for i in (at288[2], after[0], len(res.steps) - 1):
        if not res.steps[i].stability.stable:
            assert any(k2 < b.step <= i for b in res.bifurcations)
    # where the snapped-over branch is stable from 288 to 285 K, plain continuation cooling
    # from its point at 288 K lands on the same shape at 285 K as the arc-length path
    if not (res.steps[at288[2]].stability.stable and res.steps[after[0]].stability.stable):
        return
    back = Schedule("temperature", 288.0, 285.0, steps=sched.steps, path="plain",
                    stability=False)
    x288 = res.steps[at288[2]].continuation.x
    state = ContinuationState.start(x288, 288.0, 285.0, (), back.steps)
    cooled = simulate(structure.model, back, newton, state=state)
    # (to 1e-4, not the Newton tolerance: the contact barrier's stiffness adapts between
    # solves (``begin_solve``), so the potential itself depends a little on the path taken;
    # measured 2.3e-5 at smoke size, nearly a rigid shift on the floor)
    u_arc = res.steps[after[0]].displacement
    assert np.abs(cooled.steps[-1].displacement - u_arc).max() <= 1e-4 * np.abs(u_arc).max()
    assert measure(structure, cooled.steps[-1].displacement, False)["end_rotation_deg"] == \
        pytest.approx(measure(structure, u_arc, False)["end_rotation_deg"], abs=0.01)
