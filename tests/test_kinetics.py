"""Swelling kinetics verified (docs/kinetics.md): the mixed element's derivatives, its
equilibrium limit, the linearised (Terzaghi) solution of a constrained layer, the long-time
limit after a large temperature step, first-order time and second-order mesh convergence, the
equal-order pair's spurious oscillations that the stable pair does not show, and the L^2
scaling of a free cube's swelling time.

The constrained layer: a column of gel 1 high on a rigid impermeable substrate (bottom clamped,
sealed), laterally constrained (u_x = 0 on both sides, sealed), its top immersed; the bath's mu
steps by 1e-5 kT. Linearised about the stress-free reference, the layer is in uniaxial strain
e(y, t) with the top traction free: P = M e - s dmu = 0 ties e to mu locally (M = K + 4G/3, the
constrained modulus at fixed mu), and dC/dt = dJ/dt = Div(M_mob Grad mu) with the mobility
D (1 - lambda0^-3) at the reference, so e diffuses with D* = D (1 - lambda0^-3) M (s = 1), and
the thickness change follows Terzaghi's series.
"""

import logging

import numpy as np
import pytest
import scipy.sparse as sp

from hydrofold._jax import jnp
from hydrofold.assembly import ElasticEnergy
from hydrofold.assembly.mixed import MixedGel, SolventBoundary
from hydrofold.materials import NeoHookean
from hydrofold.materials.gel import PNIPAMGel
from hydrofold.materials.solvent_transport import mobility, solvent_content
from hydrofold.mesh import grid
from hydrofold.model import Clamp, Model
from hydrofold.solvers import (ContinuationOptions, History, KineticProblem, NewtonOptions,
                               Schedule, TimeSchedule, simulate, simulate_kinetics)

GEL = PNIPAMGel.pnipam()
E, NU, K, G = GEL.small_strain_moduli()
M_CONSTRAINED = K + 4.0 * G / 3.0  # P-wave modulus at fixed mu, s = 1
D_STAR = (1.0 - GEL.lambda0 ** -3) * M_CONSTRAINED  # D = 1
TIME = 1.0 / D_STAR  # H^2 / D* for H = 1
DMU = 1e-5
TOP = SolventBoundary(immersed=("top",))


@pytest.fixture(autouse=True)
def _quiet_equal_order_warning(caplog):
    caplog.set_level(logging.ERROR, logger="hydrofold.assembly.mixed")


def terzaghi(tau, terms=400):
    """(h - h0)/(h_inf - h0) of the layer at tau = D* t / H^2."""
    m = 2 * np.arange(terms) + 1
    return 1.0 - np.sum(8.0 / (m * m * np.pi**2) * np.exp(-m * m * np.pi**2 * tau / 4.0))


def layer(n, cell_type="quad9", width=0.1):
    mesh = grid([[0.0, width], [0.0, 1.0]], [1, n], cell_type)
    return Model(mesh, {"all": GEL}, [Clamp("bottom"), Clamp("left", (0,)),
                                      Clamp("right", (0,))])


def bath_step(stop, outputs=(), steps=None):
    return TimeSchedule(stop=stop, outputs=outputs, bath=History(((0.0, 0.0), (0.0, DMU))),
                        steps=steps or ContinuationOptions())


def thickness_ratio(model, st):
    """(h - h0)/(h_inf - h0): the top's rise over its drained value DMU / M (s = 1)."""
    top = model.mesh.nodes_of("top")
    return float(np.mean(st.displacement[top, 1])) / (DMU / M_CONSTRAINED)


# ------------------------------------------------------------------ the element itself
def test_solvent_content_and_mobility_are_hong_et_al():
    """v C = det F - lambda0^-3 (molecular incompressibility) and M = D (v C) (F^T F)^-1."""
    F = jnp.asarray([[1.1, 0.2, 0.0], [-0.1, 0.95, 0.05], [0.0, 0.1, 1.05]])
    p = dict(GEL.parameters())
    C = float(solvent_content(F, 300.0, p))
    assert C == pytest.approx(float(np.linalg.det(F)) - GEL.lambda0 ** -3, rel=1e-12)
    Fn = np.asarray(F)
    expected = 2.5 * C * np.linalg.inv(Fn.T @ Fn)
    np.testing.assert_allclose(np.asarray(mobility(F, 300.0, p, 2.5, 3)), expected, rtol=1e-12)
    entropic = dict(p, entropic=1.0)  # the content does not depend on T or the factor s
    assert float(solvent_content(F, 284.0, entropic)) == pytest.approx(C, rel=1e-12)


def bilayer_model(cell_type):
    dim = 3 if cell_type.startswith(("hex", "tet")) else 2
    if dim == 2:
        mesh = grid([[0.0, 3.0], [0.0, 0.5, 1.0]], [3, [2, 1]], cell_type)
        return Model(mesh, {"y0": GEL, "y1": NeoHookean(E=0.05, nu=0.3)}, [Clamp("left")])
    mesh = grid([[0.0, 2.0], [0.0, 1.0], [0.0, 0.5, 1.0]], [2, 1, [2, 1]], cell_type)
    return Model(mesh, {"z0": GEL, "z1": NeoHookean(E=0.05, nu=0.3)}, [Clamp("left")])


@pytest.mark.parametrize("cell_type", ["quad9", "quad", "triangle6", "hexahedron27",
                                       "tetra10"])
def test_monolithic_gradient_and_hessian_match_finite_differences(cell_type):
    """The step functional's gradient and the assembled (u, mu) Hessian, passive polymer
    included, against central differences at a random state with free and immersed mu."""
    model = bilayer_model(cell_type)
    problem = KineticProblem(model, SolventBoundary(immersed=("bottom",)), "superlu")
    gel = problem.gel
    assert gel.free_mu.size > 0 and gel.immersed.size > 0
    rng = np.random.default_rng(3)
    n_mu = problem.n_free - problem.n_free_u
    x_n = np.concatenate([0.02 * rng.normal(size=problem.n_free_u),
                          gel.uniform_mu()[gel.free_mu] + 0.01 * rng.normal(size=n_mu)])
    schedule = TimeSchedule(stop=1.0, temperature=History(((0.0, 300.0), (0.0, 295.0))))
    step = problem.begin_step(x_n, 0.0, 0.3, schedule)
    x = x_n + 0.01 * rng.normal(size=problem.n_free)
    g, K = problem.gradient_and_tangent(x, step)
    assert problem.solver.storage == "full"
    v = rng.normal(size=problem.n_free)
    eps = 1e-6
    fd = (problem.gradient_and_tangent(x + eps * v, step)[0]
          - problem.gradient_and_tangent(x - eps * v, step)[0]) / (2 * eps)
    assert np.linalg.norm(fd[:problem.n_free_u]) > 1e-4 and np.linalg.norm(fd[-n_mu:]) > 1e-6
    assert np.linalg.norm(K @ v - fd) <= 1e-6 * np.linalg.norm(fd)
    assert abs((K - K.T)).max() < 1e-12 * abs(K).max()  # symmetric (mobility frozen at t_n)
    slope = (problem.energy(x + eps * v, step) - problem.energy(x - eps * v, step)) / (2 * eps)
    assert slope == pytest.approx(float(g @ v), rel=1e-6)


def test_at_the_bath_mu_the_gel_residual_is_todays():
    """With mu uniform at the gel's own mu, the mixed element's displacement residual is the
    equilibrium energy's internal force (the same W), and the mu-mu block is -H (the frozen
    mobility's diffusion matrix)."""
    mesh = grid([[0.0, 2.0], [0.0, 1.0]], [3, 2], "quad9")
    model = Model(mesh, {"all": GEL}, [Clamp("left")])
    gel = MixedGel(model)
    u = 0.03 * np.random.default_rng(0).normal(size=model.dofs.n_dofs)
    start = gel.start(np.zeros(model.dofs.n_dofs))
    g_u, _, K = gel.gradient_and_hessian(u, gel.uniform_mu(), 296.0, start, 0.7,
                                         storage="full")
    np.testing.assert_allclose(g_u, ElasticEnergy(model).internal_force(u, 296.0), atol=1e-13)
    free = gel.free_mu
    H = gel.diffusion_matrix(start, 296.0, 0.7)[free][:, free]
    n_u = gel.n_free_u
    assert abs(K[n_u:, n_u:] + H).max() < 1e-14 and H.nnz > 0


# ------------------------------------------------------------------ the constrained layer
@pytest.fixture(scope="module")
def terzaghi_run():
    """The layer (40 quad9 through the height) through geometric steps to H^2/D*."""
    model = layer(40)
    taus = (0.004, 0.01, 0.02, 0.1, 1.0)
    schedule = bath_step(TIME, [tau * TIME for tau in taus],
                         ContinuationOptions(initial_step=1e-5 * TIME, grow=1.1,
                                             max_step=0.05 * TIME))
    result = simulate_kinetics(model, schedule, boundary=TOP)
    return model, {round(st.time / TIME, 6): thickness_ratio(model, st)
                   for st in result.outputs[1:]}


@pytest.mark.parametrize("tau", [0.01, 0.1, 1.0])
def test_constrained_layer_follows_terzaghi(terzaghi_run, tau):
    _, ratio = terzaghi_run
    assert ratio[tau] == pytest.approx(terzaghi(tau), rel=0.01)
    assert not ratio[tau] == pytest.approx(terzaghi(1.5 * tau), rel=0.01)  # sensitive to D*


def test_constrained_layer_rises_as_the_square_root_of_time_early(terzaghi_run):
    """U = 2 sqrt(D* t / (pi H^2)) while the front has not reached the substrate."""
    _, ratio = terzaghi_run
    taus = np.array([0.004, 0.01, 0.02])
    values = np.array([ratio[t] for t in taus])
    slope = float(np.sum(values * np.sqrt(taus)) / np.sum(taus))  # least squares in sqrt(t)
    assert slope == pytest.approx(2.0 / np.sqrt(np.pi), rel=0.01)


def test_first_order_in_time():
    """Fixed steps dt, dt/2, dt/4 to t = 0.2 H^2/D*: the differences halve (order 1)."""
    model = layer(10)
    U = []
    for k in (5, 10, 20):
        dt = 0.2 * TIME / k
        sched = bath_step(0.2 * TIME, steps=ContinuationOptions(initial_step=dt, max_step=dt,
                                                                grow=1.0))
        result = simulate_kinetics(model, sched, boundary=TOP)
        assert len(result.steps) == k + 1
        U.append(thickness_ratio(model, result.steps[-1]))
    order = np.log2((U[0] - U[1]) / (U[1] - U[2]))
    assert order == pytest.approx(1.0, abs=0.1)


def test_second_order_in_space():
    """Meshes of 4, 8, 16 cells with the same steps: the differences fall by four."""
    U = []
    dt = 0.01 * TIME
    for n in (4, 8, 16):
        model = layer(n)
        sched = bath_step(0.2 * TIME, steps=ContinuationOptions(initial_step=dt, max_step=dt,
                                                                grow=1.0))
        U.append(thickness_ratio(model, simulate_kinetics(model, sched,
                                                          boundary=TOP).steps[-1]))
    order = np.log2((U[0] - U[1]) / (U[1] - U[2]))
    assert order == pytest.approx(2.0, abs=0.2)


def test_equal_order_oscillates_where_the_stable_pair_does_not():
    """One step of dt = 1e-3 h^2/D* after the bath's step (the undrained limit, where the
    inf-sup condition matters): the equal-order pair (quad/quad) carries a checkerboard of mu
    through the layer (Bouklas, Landis & Huang 2015); the stable pair (quad9 u, linear mu,
    the same mu nodes) confines the deviation to a boundary layer of two nodes."""
    n = 20
    dt = 1e-3 * (1.0 / n) ** 2 * TIME
    profiles = {}
    for cell_type in ("quad", "quad9"):
        model = layer(n, cell_type, width=1.0 / n)
        result = simulate_kinetics(model, bath_step(dt, steps=ContinuationOptions(
            initial_step=dt)), boundary=TOP)
        gel = result.problem.gel
        nodes = gel.mu_nodes[np.abs(model.mesh.points[gel.mu_nodes, 0]) < 1e-12]
        nodes = nodes[np.argsort(-model.mesh.points[nodes, 1])]  # from the top down
        mu = result.steps[-1].chemical_potential[nodes]
        profiles[cell_type] = (mu - GEL.chemical_potential) / DMU
    equal, stable = profiles["quad"], profiles["quad9"]
    assert equal[0] == pytest.approx(1.0) and stable[0] == pytest.approx(1.0)
    signs = np.sign(equal[1:9])
    assert np.all(signs[1:] == -signs[:-1])  # alternates node by node
    assert np.min(np.abs(equal[1:7])) > 0.3  # and hardly dies out
    assert np.max(np.abs(stable[4:])) < 0.01  # a boundary layer, nothing beyond
    assert np.all(np.abs(stable[2:5]) < 0.35 * np.abs(stable[1:4]))


# ------------------------------------------------------------------ nonlinear limits
def free_square(length=1.0, n=4, cell_type="quad9"):
    dim = 3 if cell_type.startswith("hex") else 2
    mesh = grid([[0.0, length / 2]] * dim, [n] * dim, cell_type)
    planes = ("xmin", "ymin", "zmin")[:dim]  # symmetry planes: rollers, sealed
    return Model(mesh, {"all": GEL}, [Clamp(p, (k,)) for k, p in enumerate(planes)]), planes


def test_long_time_state_after_a_large_temperature_step_is_the_equilibrium():
    """300 -> 290 K at t = 0 (the gel swells by 78 %): long after, u equals the equilibrium
    solver's at 290 K to 1e-6 and mu is the bath's everywhere."""
    model, planes = free_square()
    tight = NewtonOptions(rtol=1e-12, atol=1e-14)
    sched = TimeSchedule(stop=400.0, temperature=History(((0.0, 300.0), (0.0, 290.0))),
                         steps=ContinuationOptions(initial_step=1e-3, grow=1.5, max_step=50.0))
    result = simulate_kinetics(model, sched, tight, boundary=SolventBoundary(sealed=planes))
    u_eq = simulate(model, Schedule("temperature", 300.0, 290.0), tight).displacement
    final = result.steps[-1]
    assert result.steps[0].temperature == 300.0  # the start is the state before the jump
    assert result.steps[1].temperature == 290.0
    assert final.gel_volume_ratio == pytest.approx(1.78, abs=0.01)
    assert result.steps[5].gel_volume_ratio < 1.1  # it took time to get there
    assert np.max(np.abs(final.displacement - u_eq)) <= 1e-6 * np.max(np.abs(u_eq))
    mu = final.chemical_potential[result.problem.gel.mu_nodes]
    np.testing.assert_allclose(mu, GEL.chemical_potential, atol=1e-9)


def half_time(length, n):
    """Time to half the volume change of a free gel cube (an eighth with symmetry planes)
    after 300 -> 296 K; the first step is not scaled with the size (the path differs)."""
    model, planes = free_square(length, n, "hexahedron27")
    final = GEL.free_swelling(296.0).stable_stretches
    v_inf = (min(final, key=lambda s: abs(s - GEL.lambda0)) / GEL.lambda0) ** 3
    sched = TimeSchedule(stop=0.2 * length**2,
                         temperature=History(((0.0, 300.0), (0.0, 296.0))),
                         steps=ContinuationOptions(initial_step=1e-4, grow=1.3,
                                                   max_step=0.01 * length**2))
    result = simulate_kinetics(model, sched, boundary=SolventBoundary(sealed=planes))
    t = np.array([st.time for st in result.steps])
    f = (np.array([st.gel_volume_ratio for st in result.steps]) - 1.0) / (v_inf - 1.0)
    k = int(np.flatnonzero(f >= 0.5)[0])
    return t[k - 1] + (0.5 - f[k - 1]) * (t[k] - t[k - 1]) / (f[k] - f[k - 1])


def test_free_cube_half_time_scales_with_the_square_of_its_size():
    small, large = half_time(1.0, 2), half_time(2.0, 2)
    assert large / small == pytest.approx(4.0, rel=0.01)
    assert small == pytest.approx(0.16, rel=0.05)  # regression (hex27 2 x 2 x 2 eighth)


def test_sealed_gel_keeps_its_solvent():
    """A gel sealed all round cannot swell: cooled, it keeps its volume (the residual-merit
    path for a singular diffusion matrix) while its mu drops."""
    mesh = grid([[0.0, 1.0], [0.0, 1.0]], [2, 2], "quad9")
    model = Model(mesh, {"all": GEL}, [Clamp("left", (0,)), Clamp("bottom", (1,))])
    sched = TimeSchedule(stop=1.0, temperature=History(((0.0, 300.0), (0.0, 296.0))),
                         steps=ContinuationOptions(initial_step=0.1))
    result = simulate_kinetics(model, sched, boundary=SolventBoundary(sealed=("boundary",)))
    assert result.problem.merit == "residual"
    final = result.steps[-1]
    assert final.gel_volume_ratio == pytest.approx(1.0, abs=1e-10)
    mu = final.chemical_potential[result.problem.gel.mu_nodes]
    assert np.all(mu < GEL.chemical_potential - 1e-3)  # colder gel, same water: lower mu


def test_diffusivity_rescales_time():
    """Doubling D halves the time: the state at t with D = 2 is the state at 2t with D = 1."""
    out = []
    for D, stop in ((1.0, 0.2 * TIME), (2.0, 0.1 * TIME)):
        gel = PNIPAMGel.pnipam(diffusivity=D)
        mesh = grid([[0.0, 0.1], [0.0, 1.0]], [1, 8], "quad9")
        model = Model(mesh, {"all": gel}, [Clamp("bottom"), Clamp("left", (0,)),
                                           Clamp("right", (0,))])
        dt = stop / 10
        sched = bath_step(stop, steps=ContinuationOptions(initial_step=dt, max_step=dt,
                                                          grow=1.0))
        out.append(thickness_ratio(model, simulate_kinetics(model, sched,
                                                            boundary=TOP).steps[-1]))
    assert out[0] == pytest.approx(out[1], rel=1e-9) and 0.3 < out[0] < 0.7


def test_symmetric_indefinite_solver_reports_the_saddle_inertia():
    """The monolithic tangent has as many negative eigenvalues as free mu unknowns (a minimum
    in u, a maximum in mu): the inertia PARDISO reports (where it is installed)."""
    problem = KineticProblem(layer(6), TOP)
    if problem.solver.name != "pardiso":
        pytest.skip("pypardiso is not installed")
    sched = bath_step(1.0)
    x0 = problem.gel.join(np.zeros(problem.n_free_u), problem.gel.uniform_mu())
    step = problem.begin_step(x0, 0.0, 0.1, sched)
    g, K = problem.gradient_and_tangent(x0, step)
    problem.solver.solve(K, np.ones(problem.n_free))
    n_mu = problem.n_free - problem.n_free_u
    assert problem.solver.inertia == (problem.n_free_u, n_mu)
    full = (K + sp.triu(K, 1).T).toarray()
    assert np.sum(np.linalg.eigvalsh(full) < 0) == n_mu


# ------------------------------------------------------------------ histories in time
def test_histories_have_left_limits_breakpoints_and_jumps():
    history = History(((0.0, 300.0), (1.0, 300.0), (1.0, 290.0), (3.0, 284.0)))
    assert history(1.0) == 290.0 and history.before(1.0) == 300.0  # right-continuous
    assert history.before(2.0) == history(2.0) == 287.0
    assert history.before(0.0) == history.before(-1.0) == 300.0
    assert history.before(3.0) == history.before(5.0) == 284.0
    assert history.jumps() == (1.0,)
    sched = TimeSchedule(stop=2.5, temperature=history,
                         bath=History(((0.0, 0.0), (0.5, 0.0), (0.5, 1e-3))))
    assert sched.breakpoints == (0.5, 1.0) and sched.jumps == (0.5, 1.0)  # 3.0: after stop
    assert sched.temperature_at(1.0) == 300.0 and sched.temperature_at(1.0 + 1e-12) < 300.0
    assert sched.bath_at(0.5) == 0.0 and sched.bath_at(0.6) == 1e-3


def test_a_quench_between_outputs_is_applied_when_it_happens():
    """300 -> 290 K at t_q = 0.37, between the outputs 0.2 and 1: a step lands on t_q, the
    state there is the unquenched one (the start, untouched), and from t_q on the gel
    responds exactly as one quenched at t = 0 (the steps start again from the initial step
    after a jump, so the two take the same steps)."""
    model, planes = free_square(n=2)
    boundary = SolventBoundary(sealed=planes)
    steps = ContinuationOptions(initial_step=1e-3, min_step=1e-9, max_step=0.05)
    t_q, stop = 0.37, 1.0
    quenched = simulate_kinetics(model, TimeSchedule(
        stop=stop, outputs=(0.2,), steps=steps,
        temperature=History(((0.0, 300.0), (t_q, 300.0), (t_q, 290.0)))), boundary=boundary)
    at_zero = simulate_kinetics(model, TimeSchedule(
        stop=stop - t_q, steps=steps, temperature=History(((0.0, 300.0), (0.0, 290.0)))),
        boundary=boundary)
    times = [st.time for st in quenched.steps]
    k = times.index(t_q)  # a step lands exactly on the quench
    assert not quenched.steps[k].record.output
    for st in quenched.steps[:k + 1]:  # before the quench (and at it): unquenched
        assert st.temperature == 300.0
        assert np.array_equal(st.displacement, quenched.steps[0].displacement)
    after = quenched.steps[k + 1:]
    assert len(after) == len(at_zero.steps) - 1 and after[0].temperature == 290.0
    for a, b in zip(after, at_zero.steps[1:]):
        assert a.time - t_q == pytest.approx(b.time, rel=1e-9, abs=1e-12)
        assert a.gel_volume_ratio == pytest.approx(b.gel_volume_ratio, abs=1e-8)
    assert after[-1].gel_volume_ratio > 1.4  # and it did swell


def test_two_gels_of_different_lambda0_reach_the_equilibrium_each_at_its_own_bath():
    """A clamped strip of two gel layers, lambda0 1.5 under 1.4 (bath mu -0.0343 and
    -0.0441 kT), immersed all round and sharing the nodes of their interface, quenched
    300 -> 296 K: long after, u equals the equilibrium solver's (both gels at their own
    bath mu) and each gel's mu is its bath's, the interface included."""
    low, high = PNIPAMGel.pnipam(lambda0=1.5), PNIPAMGel.pnipam(lambda0=1.4)
    assert abs(low.chemical_potential - high.chemical_potential) > 5e-3
    mesh = grid([[0.0, 2.0], [0.0, 0.25, 0.5]], [4, 1], "quad9")
    model = Model(mesh, {"y0": low, "y1": high}, [Clamp("left")])
    tight = NewtonOptions(rtol=1e-12, atol=1e-14)
    sched = TimeSchedule(stop=300.0, temperature=History(((0.0, 300.0), (0.0, 296.0))),
                         steps=ContinuationOptions(initial_step=1e-3, max_step=50.0))
    result = simulate_kinetics(model, sched, tight)
    u_eq = simulate(model, Schedule("temperature", 300.0, 296.0), tight).displacement
    final = result.steps[-1]
    assert np.max(np.abs(u_eq)) > 0.3  # the bilayer of gels bends
    assert np.max(np.abs(final.displacement - u_eq)) <= 1e-8 * np.max(np.abs(u_eq))
    owner = model.material_of_cell()
    interface = np.intersect1d(mesh.cells[mesh.cells_of("y0")], mesh.cells[mesh.cells_of("y1")])
    for k, gel in enumerate((low, high)):
        np.testing.assert_allclose(final.cell_mu[owner == k], gel.chemical_potential,
                                   atol=1e-12)
        corners = np.setdiff1d(mesh.cells[owner == k][:, :4], interface)
        np.testing.assert_allclose(final.chemical_potential[corners], gel.chemical_potential,
                                   atol=1e-12)
    # the nodes of the interface (written once): the mean of the two, weighted by the
    # volume each gel brings
    np.testing.assert_allclose(final.chemical_potential[interface],
                               0.5 * (low.chemical_potential + high.chemical_potential),
                               atol=1e-12)
