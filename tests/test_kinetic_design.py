"""A design through time (hydrofold.design.KineticDesignProblem): objective terms on the
states of a kinetic path at chosen times, the gradient by the kinetic adjoint (builder lengths
that move the mesh through the reference coordinates, a passive material field through its
parameters), against finite differences of whole paths on the same fixed times.

The structure: a small sequential-folding beam (a thin and a thick gel hinge, 2 cells per
unit length, one row per layer: 80 quad9 cells), quenched 300 -> 284 K by t = 0.5, on fixed
steps to t = 2; contact off. The objective: the thin hinge at 60 % of its fold at t = 1, the
thick one at least 30 % by t = 1.5 (the one-sided term, active: it falls short), both hinge
angles against 90 deg at t = 2.
"""

from dataclasses import replace

import numpy as np
import pytest

from hydrofold.analysis.objectives import FoldAngles, FoldFraction
from hydrofold.analysis.objectives import evaluate as evaluate_term
from hydrofold.design import KineticDesignProblem, MaterialVariable, StructureVariable
from hydrofold.design import kinetic
from hydrofold.errors import ConfigError
from hydrofold.solvers import History, TimeSchedule
from hydrofold.solvers.kinetics_adjoint import CheckpointedPath, KineticAdjoint
from hydrofold.structures import BUILDERS

PARAMS = dict(side=3.0, clamp_length=1.0, order=["thin", "thick"], thin_width=0.8,
              thick_width=1.5, thin_thickness=0.5, cells_per_unit=2, cells_through=2,
              contact=False, stop=2.0)
SCHEDULE = TimeSchedule(stop=2.0, temperature=History(((0.0, 300.0), (0.5, 284.0))))
TIMES = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0)
OBJECTIVE = [FoldFraction(0.6, 1.0, hinges=(0,)),
             FoldFraction(0.45, 1.5, hinges=(1,), mode="by", weight=10.0),
             FoldAngles(90.0, 2.0, weight=1e-3)]
VARIABLES = [StructureVariable("thin_width", "thin_width", 0.6, 1.0),
             StructureVariable("thin_thickness", "thin_thickness", 0.4, 0.6),
             StructureVariable("thick_width", "thick_width", 1.2, 1.8),
             MaterialVariable("E", "polymer", "E", 0.5, 2.0, log=True)]


def build(params):
    return BUILDERS["sequential_folding"](**params)


def problem(times=TIMES, variables=VARIABLES, objective=OBJECTIVE):
    return KineticDesignProblem(build, PARAMS, variables, objective, SCHEDULE, times=times,
                                linear_solver="superlu")


@pytest.fixture(scope="module")
def checked():
    p = problem()
    return p, p.check_gradient(directions=3, steps=(1e-3, 3e-4, 1e-4))


def test_gradient_through_time_matches_differences(checked):
    """Three random directions over the four variables (three lengths that move the mesh, a
    modulus): adjoint against differences of the objective of whole paths, to 1e-6."""
    p, check = checked
    assert check.base.objective > 0.0
    assert all(abs(a) > 1e-4 for a in check.adjoint)
    assert check.max_relative_error <= 1e-6, check.relative_errors
    assert check.passed


def test_every_variable_moves_the_objective(checked):
    """Each component of the gradient matters (none is zero by construction), and the
    one-sided term is active at the start (the thick hinge falls short at t = 1.5)."""
    p, check = checked
    assert np.all(np.abs(check.base.gradient) > 1e-4)
    assert check.base.terms["fold_fraction@1.5"] > 1e-3


class FlippedCoordinates(KineticAdjoint):
    """The adjoint's coordinate share with the equilibrium adjoint's sign (``K lambda =
    +dJ/du`` there, ``-dJ/dy`` here)."""

    def sensitivities(self, dJ, coordinates=False):
        sens = super().sensitivities(dJ, coordinates)
        return replace(sens, coordinates=None if sens.coordinates is None
                       else -sens.coordinates)


def test_the_sign_of_the_coordinate_share_matters(checked, monkeypatch):
    """With the coordinate share's sign flipped the lengths' gradient is far off: the check
    above can fail."""
    p, check = checked
    monkeypatch.setattr(kinetic, "KineticAdjoint", FlippedCoordinates)
    wrong = p.evaluate(p.z0).gradient
    exact = check.base.gradient
    assert np.all(np.abs(wrong[:3] - exact[:3]) > 0.1 * np.abs(exact[:3]))
    assert wrong[3] == pytest.approx(exact[3], rel=1e-5)  # the modulus (default Newton)


def test_fixed_times_default_to_the_starting_design_path():
    """Without times, the steps are those the starting design's path took (its step
    control), every objective time among them; a design elsewhere follows them."""
    p = problem(times=None, variables=VARIABLES[:1], objective=OBJECTIVE[:1])
    steps = p.step_times
    assert len(steps) > 6 and 1.0 in steps and steps[-1] == pytest.approx(1.0)
    ev = p.evaluate(np.array([0.7]), gradient=False)
    assert np.isfinite(ev.objective)


@pytest.mark.parametrize("kwargs, field", [
    (dict(objective=[FoldAngles(90.0, 3.0)]), "design.objective.time"),
    (dict(times=(0.5, 2.5)), "design.times"),
])
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises(ConfigError) as exc:
        problem(**kwargs)
    assert exc.value.field == field


def test_a_fold_fraction_needs_known_hinges():
    with pytest.raises(ConfigError) as exc:
        problem(objective=[FoldFraction(0.5, 1.0, hinges=(2,))])
    assert exc.value.field == "objective.hinges"


def test_fold_fraction_modes_against_the_hinge_angles():
    """The three modes of FoldFraction against their formulas at the hinge angles of a
    state (f = angle / 90: 'at' (f - F)^2, 'by' softplus(F - f)^2, 'until' softplus(f -
    F)^2, softplus(v) = s log(1 + e^(v/s)))."""
    p = problem(variables=VARIABLES[:1])
    structure = p.structure(p.values(p.z0))
    path = p.path(structure, p.newton)
    X = structure.mesh.points
    x = X + path.fields(4)[0].reshape(X.shape)  # t = 1
    angles = FoldAngles.angles(FoldAngles(90.0, 1.0).prepare(structure), x, X)
    f = angles / 90.0
    assert 0.2 < f[1] < f[0] < 0.8

    def softplus(v, s=0.02):
        return s * np.log1p(np.exp(v / s))

    for mode, F, expected in (("at", 0.4, np.mean((f - 0.4) ** 2)),
                              ("by", 0.4, np.mean(softplus(0.4 - f) ** 2)),
                              ("until", 0.4, np.mean(softplus(f - 0.4) ** 2)),
                              ("by", 0.45, softplus(0.45 - f[1]) ** 2)):
        hinges = (1,) if F == 0.45 else None
        term = FoldFraction(F, 1.0, hinges=hinges, mode=mode).prepare(structure)
        value = evaluate_term(term, x, X)[0]
        assert value == pytest.approx(expected, rel=1e-10), mode


def test_a_long_path_checkpoints_its_states_with_the_same_gradient(checked, monkeypatch):
    """Above CHECKPOINT_ABOVE fixed steps the design's path keeps every ceil(sqrt(N))-th
    state and the backward sweep recomputes the rest: the same objective and gradient as
    the path that keeps every state (here forced on the 6-step path)."""
    p, _ = checked
    z = p.z0 + 0.05  # a design the fixture's cache does not answer
    ref = p.evaluate(z)
    assert not isinstance(p.path(p.structure(p.values(z)), p.newton), CheckpointedPath)
    monkeypatch.setattr(kinetic, "CHECKPOINT_ABOVE", 0)
    cut = problem()
    path = cut.path(cut.structure(cut.values(z)), cut.newton)
    assert path.segment == 3 and sorted(path.checkpoints) == [0, 3, 6]
    ev = cut.evaluate(z)
    assert ev.objective == pytest.approx(ref.objective, rel=1e-12)
    np.testing.assert_allclose(ev.gradient, ref.gradient, rtol=1e-9,
                               atol=1e-12 * np.abs(ref.gradient).max())
