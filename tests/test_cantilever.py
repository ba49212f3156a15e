"""Bending without locking: a slender plane-strain cantilever under its own weight.

Reference: Timoshenko beam theory in plane strain, tip deflection
q L^4 / (8 E' I) + q L^2 / (2 kappa G A) with E' = E / (1 - nu^2), q = rho g H, kappa = 5/6,
and a fine quadratic mesh (160 x 8) as the converged finite-element answer.
"""

import pytest

from hydrofold.materials import NeoHookean
from hydrofold.mesh import grid
from hydrofold.model import Clamp, Gravity, Model
from hydrofold.solvers import NewtonOptions, solve_static

L, H, E, RHO_G = 20.0, 0.5, 1e5, 0.01


def tip_deflection(cell_type, nx, ny, nu, volumetric="full"):
    mesh = grid([[0, L], [0, H]], [nx, ny], cell_type)
    model = Model(mesh, {"all": NeoHookean(E=E, nu=nu, density=1.0)}, [Clamp("left")],
                  gravity=Gravity((0.0, -RHO_G)), volumetric_integration=volumetric)
    u, res = solve_static(model, newton_options=NewtonOptions(tangent="exact"))
    assert res.converged
    return -u[mesh.nodes_of("right"), 1].mean()


def beam_theory(nu):
    Ep = E / (1 - nu**2)
    G = E / (2 * (1 + nu))
    q = RHO_G * H
    return q * L**4 / (8 * Ep * H**3 / 12) + q * L**2 / (2 * 5 / 6 * G * H)


@pytest.fixture(scope="module")
def converged():
    return {0.3: tip_deflection("quad9", 160, 8, 0.3),
            0.49: tip_deflection("quad9", 160, 8, 0.49, "reduced")}


@pytest.mark.parametrize("cell_type", ["quad9", "quad8"])
def test_two_quadratic_cells_through_the_thickness_within_one_percent(cell_type, converged):
    d = tip_deflection(cell_type, 40, 2, 0.3)
    assert d == pytest.approx(converged[0.3], rel=0.01)
    assert d == pytest.approx(beam_theory(0.3), rel=0.01)


def test_linear_quads_lock_in_bending(converged):
    # the same cell count with linear quads is far too stiff: the quadratic cells matter
    d = tip_deflection("quad", 40, 2, 0.3)
    assert d < 0.9 * converged[0.3]


def test_nearly_incompressible_does_not_lock_with_reduced_volumetric(converged):
    nu = 0.49
    d_reduced = tip_deflection("quad9", 40, 2, nu, "reduced")
    d_full = tip_deflection("quad9", 40, 2, nu, "full")
    assert converged[0.49] == pytest.approx(beam_theory(nu), rel=0.01)
    assert d_reduced == pytest.approx(converged[0.49], rel=0.01)
    # full integration locks measurably at nu = 0.49 (this is why the option exists)
    assert d_full < d_reduced
    assert abs(d_full / converged[0.49] - 1) > 0.012
