"""The PNIPAM gel in finite elements against its scalar swelling equilibria."""

import numpy as np
import pytest

from hydrofold.materials import PNIPAMGel
from hydrofold.materials.swelling_equilibria import (constrained_swelling_stretch,
                                          free_swelling_stretches,
                                          plane_strain_swelling_stretch)
from hydrofold.mesh import box, rectangle
from hydrofold.model import Clamp, Model
from hydrofold.solvers import ContinuationOptions, NewtonOptions, Schedule, simulate

OUTPUTS = (296.0, 290.0, 284.0, 273.0)
TIGHT = NewtonOptions(rtol=1e-11, atol=1e-13)


def _at(mesh, point):
    return lambda x: np.linalg.norm(x - np.asarray(point), axis=1) < 1e-9


def _cool(model):
    sched = Schedule("temperature", 300.0, 273.0, outputs=OUTPUTS,
                     steps=ContinuationOptions(initial_step=2.0))
    return simulate(model, sched, TIGHT).outputs[1:]


def test_free_gel_cube_swells_to_the_scalar_equilibrium():
    gel = PNIPAMGel.pnipam()
    mesh = box(1.0, 1.0, 1.0, 2, 2, 2, "hexahedron")
    for name, p in {"o": (0, 0, 0), "x": (1, 0, 0), "y": (0, 1, 0)}.items():
        mesh = mesh.with_node_region(name, _at(mesh, p))
    # rigid motion removed only: 3 + 2 + 1 constraints
    model = Model(mesh, {"all": gel}, [Clamp("o"), Clamp("x", (1, 2)), Clamp("y", (2,))])
    states = _cool(model)
    assert [s.temperature for s in states] == list(OUTPUTS)
    for st in states:
        eq = free_swelling_stretches(st.temperature, gel.chemical_potential)
        assert eq.n_equilibria == 1
        expected = eq.stretch_from_reference(gel.lambda0)[0]
        F = 1.0 + st.displacement[mesh.nodes_of("x")[0], 0]
        assert F == pytest.approx(expected, abs=1e-6)
        # homogeneous: every node follows the same stretch in every direction
        assert np.allclose(st.displacement, (expected - 1.0) * mesh.points, atol=1e-6)
    assert 1.0 + states[-1].displacement.max() == pytest.approx(1.3860, abs=1e-4)


def test_gel_layer_on_a_rigid_substrate_swells_uniaxially():
    gel = PNIPAMGel.pnipam()
    mesh = box(1.0, 1.0, 0.5, 2, 2, 1, "hexahedron")
    model = Model(mesh, {"all": gel}, [Clamp("bottom"), Clamp("left", (0,)), Clamp("right", (0,)),
                                       Clamp("front", (1,)), Clamp("back", (1,))])
    for st in _cool(model):
        eq = constrained_swelling_stretch(st.temperature, gel.chemical_potential, gel.lambda0)
        expected = eq.stretch_from_dry[-1] / gel.lambda0
        top = mesh.nodes_of("top")
        assert 1.0 + st.displacement[top, 2].mean() / 0.5 == pytest.approx(expected, abs=1e-6)
        assert np.abs(st.displacement[:, :2]).max() < 1e-12


def test_plane_strain_gel_block_matches_its_scalar_case():
    gel = PNIPAMGel.pnipam()
    mesh = rectangle(1.0, 1.0, 2, 2, "quad9")
    mesh = mesh.with_node_region("o", _at(mesh, (0, 0))).with_node_region("x", _at(mesh, (1, 0)))
    model = Model(mesh, {"all": gel}, [Clamp("o"), Clamp("x", (1,))])
    for st in _cool(model):
        eq = plane_strain_swelling_stretch(st.temperature, gel.chemical_potential, gel.lambda0)
        expected = eq.stretch_from_dry[0] / gel.lambda0
        assert 1.0 + st.displacement[mesh.nodes_of("x")[0], 0] == pytest.approx(expected,
                                                                                  abs=1e-6)
    # with one direction held, the gel takes up less solvent in all (volume) but stretches
    # further in the free directions than in free swelling
    free = free_swelling_stretches(273.0, gel.chemical_potential).stretch_from_reference(1.5)[0]
    assert expected > free and expected**2 < free**3
