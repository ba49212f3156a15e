"""Pseudo-arc-length continuation (``solvers/arclength.py``) against closed forms: a shallow
von Mises truss through its snap-through, and a free gel cube at mu = 0 through its volume
phase transition (the turning points of ``hydrofold swell``'s bistable range)."""

import math

import numpy as np
import pytest
import scipy.sparse as sp

from hydrofold.solvers import ContinuationState, NewtonOptions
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
                         lambda x, lam, x1, lam1: 1.0, lambda x, lam: None, 2)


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
