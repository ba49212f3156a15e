"""Neo-Hookean cube benchmark: hydrofold against FElupe on the same mesh, in the same run.

Problem: W = mu/2 (I1 - 3 - 2 ln J) + lambda/2 (ln J)^2, mu = 1, lambda = 10; the unit cube
as n x n x n hex8 cells with 2x2x2 Gauss points; the face x = 0 clamped (all components); the
face x = 1 pulled to u_x = 0.5 in 5 equal load steps, its u_y and u_z free. Output: the
reaction force sum(r_x) on x = 1, Newton iterations, and per-iteration times of assembly and
of the linear solve.

The same Newton for both codes (written here around each code's own assembly calls):

- every step starts from the last equilibrium with the linearised response to the increment
  of the prescribed values (the Dirichlet predictor): K_ff dx = -(r_f + K_fp du_p). FElupe
  does this in ``felupe.solve.solve`` with ``ext0``; hydrofold in
  ``EquilibriumSolver.dirichlet_predictor`` (here with ``TotalPotential.tangent_action`` for
  K_fp du_p, reusing the residual and tangent of the last equilibrium, as FElupe does);
- then full Newton steps until ||r_f|| <= 1e-8 ||r_f at the first residual evaluation after
  the predictor|| (the reference hydrofold's own ``newton`` takes inside ``simulate``);
- ``newton_iterations`` counts linear solves (the predictor included), over the 5 steps.
  ``--cross-check`` runs hydrofold's ``simulate`` and FElupe's ``newtonraphson`` as well:
  at n = 10 all four give 20 iterations and the same reaction to 10 digits.

Timed per iteration: assembly (hydrofold: ``TotalPotential.gradient_and_tangent``, which returns the
free-free upper-triangle CSR; FElupe: ``SolidBody.assemble.vector`` + ``.matrix`` + the
partition to the free-free block + ``scipy.sparse.triu`` when the solver takes the upper
triangle) and solve (numerical factorisation + back substitution). FElupe runs once per
``--felupe-solver`` (default: both): ``pardiso-spd``, the SPD PARDISO of hydrofold's kind
handed to FElupe (one handle, symbolic analysis only when the pattern changes: the same
factorisation, so the comparison is of the assembly), and ``pypardiso-spsolve``, what FElupe's
documented ``solver=pypardiso.spsolve`` does (general LU of the full matrix, analysed at
every call). Medians over the iterations; JIT compilation and
first MKL calls are excluded by that warm-up on the same mesh. hydrofold's Dirichlet
predictor (``tangent_action``) is reported apart, as ``extra_s_per_iter.predictor``. Each
(code, n) runs in its own subprocess, so the peak resident memory (``ru_maxrss``, imports
included) is per run; the mesh is hydrofold's ``box``, handed to FElupe through a file.

Usage::

    python benchmarks/cube.py --n 10 20 30 [--json]
    python benchmarks/cube.py --compare-felupe --n 10     # FElupe material paths and solvers
    python benchmarks/cube.py --profile --n 30            # where the assembly time goes
    python benchmarks/cube.py --cross-check --n 10        # against each code's own driver
    python benchmarks/cube.py --n 30 --hydrofold-solver pardiso-spd   # solver what-if

Exit status 1, with a ``FAILURE:`` line on stderr, when the reactions of the two codes differ
by more than 1e-7 relative at some n (or miss 1.12847357 at n = 10). See README.md.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy.sparse as sp

MU, LMBDA = 1.0, 10.0
U_END = 0.5  # final u_x on x = 1
N_STEPS = 5
RTOL = 1e-8
MAX_ITERATIONS = 25
TEMPERATURE = 300.0  # K (the neo-Hookean energy does not depend on it)


def _load(temperature: float, load_factor: float):
    """hydrofold's LoadState (hydrofold is imported only in its own subprocess)."""
    from hydrofold.model import LoadState

    return LoadState(temperature, load_factor)
REACTION_N10 = 1.12847357  # FIELD-NOTES: FElupe and an independent implementation agree
AGREEMENT = 1e-7  # relative agreement demanded between the two codes
FELUPE_MATERIALS = ("neohooke-compressible", "neohooke-compressible-threads",
                    "hyperelastic-tensortrax", "hyperelastic-jax")
FELUPE_SOLVERS = ("pardiso-spd", "pardiso-spd-hydrofold", "pypardiso-spsolve", "scipy-spsolve")
DEFAULT_FELUPE_MATERIAL = "neohooke-compressible"  # fastest measured (README)
#: FElupe runs once per solver: with the SPD PARDISO given to it here (the fastest measured,
#: and hydrofold's own method: the comparison of the assembly alone), and with
#: ``pypardiso.spsolve``, the fastest solver FElupe documents (``solver=pypardiso.spsolve``).
DEFAULT_FELUPE_SOLVERS = ("pardiso-spd", "pypardiso-spsolve")
DEFAULT_FELUPE_SOLVER = DEFAULT_FELUPE_SOLVERS[0]


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def young_poisson(mu: float, lmbda: float) -> tuple[float, float]:
    """(E, nu) of the Lame constants (mu, lambda)."""
    return mu * (3 * lmbda + 2 * mu) / (lmbda + mu), lmbda / (2 * (lmbda + mu))


class Pardiso:
    """MKL PARDISO through pypardiso (one handle), timing factorisation and back substitution.

    mtype 2: SPD Cholesky of the upper triangle; 11: general LU of the full matrix, analysed
    and factorised afresh at every call (what ``solver=pypardiso.spsolve`` does).
    ``reuse``: the symbolic analysis (fill-reducing ordering) is done once and only the
    numerical factorisation is repeated while the pattern is unchanged, as hydrofold's
    ``PardisoSolver`` does. ``hydrofold_iparm``: its ``set_iparm(1, 2)``; otherwise MKL's
    defaults (iparm(1) = 0)."""

    def __init__(self, mtype: int, reuse: bool, hydrofold_iparm: bool = False):
        import pypardiso

        self.ps = pypardiso.PyPardisoSolver(mtype=mtype)  # costs ~0.5 s: create once
        if hydrofold_iparm:
            self.ps.set_iparm(1, 2)
        self.reuse = reuse
        self.pattern = None

    def solve(self, K_csr, b, times: dict) -> np.ndarray:
        ps = self.ps
        K_csr.sort_indices()
        ps._check_A(K_csr)
        rhs = ps._check_b(K_csr, np.asarray(b, dtype=float))
        same = (self.reuse and self.pattern is not None
                and np.array_equal(self.pattern[0], K_csr.indptr)
                and np.array_equal(self.pattern[1], K_csr.indices))
        t0 = time.perf_counter()
        ps.set_phase(22 if same else 12)
        ps._call_pardiso(K_csr, np.zeros_like(rhs))
        t1 = time.perf_counter()
        ps.set_phase(33)
        x = ps._call_pardiso(K_csr, rhs)
        t2 = time.perf_counter()
        if self.reuse:
            self.pattern = (K_csr.indptr.copy(), K_csr.indices.copy())
        else:
            ps.free_memory(everything=True)
        times["factorization"].append(t1 - t0)
        times["back_substitution"].append(t2 - t1)
        times["back_substitutions"] += 1
        return np.ravel(x)


class ScipySpsolve:
    """scipy.sparse.linalg.spsolve (SuperLU) of the full matrix: FElupe's default solver."""

    def solve(self, K_csr, b, times: dict) -> np.ndarray:
        import scipy.sparse.linalg as spla

        t0 = time.perf_counter()
        x = spla.spsolve(sp.csc_matrix(K_csr), b)
        times["factorization"].append(time.perf_counter() - t0)
        times["back_substitution"].append(0.0)
        times["back_substitutions"] += 1
        return np.ravel(x)


# --------------------------------------------------------------------------- the two codes
class HydrofoldCube:
    """The benchmark on hydrofold's ``TotalPotential`` and its linear solver ``PardisoSolver``, or
    (``solver="pardiso-spd"``, to measure what a fix of that solver would give) the
    ``Pardiso`` above with MKL's defaults, the one FElupe gets here."""

    code = "hydrofold"

    def __init__(self, n: int, mesh_out: str | None = None, solver: str = "hydrofold",
                 method: str = "auto", linear: str = "pardiso"):
        from hydrofold.materials import NeoHookean
        from hydrofold.mesh import box
        from hydrofold.model import Clamp, Model, Prescribed
        from hydrofold.solvers import EquilibriumSolver, NewtonOptions, build_potential

        self.mesh = box(1.0, 1.0, 1.0, n, n, n, "hexahedron")
        if mesh_out:
            np.savez(mesh_out, points=self.mesh.points, cells=self.mesh.cells)
        E, nu = young_poisson(MU, LMBDA)
        model = Model(self.mesh, {"all": NeoHookean(E, nu)},
                      [Clamp("xmin"), Prescribed("xmax", 0, U_END)])
        self.system = build_potential(model)
        self.solver = EquilibriumSolver(self.system, NewtonOptions(tangent="exact", rtol=RTOL,
                                                        linear_method=method), linear)
        self.free = self.system.free_dofs
        self.n_free = self.system.n_free
        self.s = 0.0
        self.u = np.zeros(self.system.n_dofs)
        self.extra_times: dict = {"predictor": []}
        self.material_path = ("NeoHookean (JAX AD in the invariants, chain rule and "
                              "contraction in numba)")
        self.linear_solver = (f"hydrofold {self.solver.linear.name} "
                              f"({self.solver.linear.storage} CSR; linear_method {method})")
        self.storage = self.solver.linear.storage
        self.pardiso = None
        if solver == "pardiso-spd":
            self.storage = "upper"
            self.pardiso = Pardiso(2, reuse=True)
            self.linear_solver = "pardiso-spd (the benchmark's, not hydrofold's)"

    def warm_up(self):
        """Compile the JAX and numba kernels and load MKL on this mesh (not timed)."""
        rng = np.random.default_rng(0)
        u = 1e-3 * rng.standard_normal(self.system.n_dofs)
        g, K = self.system.gradient_and_tangent(u, _load(TEMPERATURE, 0.0), False,
                                                 self.storage)
        self.system.tangent_action(u, TEMPERATURE, u)
        self.system.energy(u, TEMPERATURE)
        self.solve(K, -g[self.free], {"factorization": [], "back_substitution": [],
                                      "back_substitutions": 0, "krylov": []})
        linear = self.solver.linear
        # the warm-up's factorization (of another state) must not precondition the run
        getattr(linear, "inner", linear).last = None
        linear.stats.__init__()

    def assemble(self):
        """(r_f, K_ff upper CSR, r over all dofs) at the current state."""
        r, K = self.system.gradient_and_tangent(self.u, _load(TEMPERATURE, self.s), False,
                                                 self.storage)
        self._r = r
        return r[self.free], K

    def predictor_rhs(self, s_new: float) -> np.ndarray:
        """-(r_f + K_fp du_p) at the current (equilibrium) state for the jump to ``s_new``."""
        t0 = time.perf_counter()
        du = np.zeros(self.system.n_dofs)
        du[self.system.dofs.prescribed] = (s_new - self.s) * self.system.dofs.values
        Kdu = self.system.tangent_action(self.u, TEMPERATURE, du)
        self._du_p = du
        self.extra_times["predictor"].append(time.perf_counter() - t0)
        return -(self._r + Kdu)[self.free]

    def apply(self, dx: np.ndarray, s_new: float | None = None):
        if s_new is not None:  # the predictor: prescribed jump + free increment
            self.u = self.u + self._du_p
            self.s = s_new
        self.u[self.free] += dx

    def solve(self, K, b, times: dict, rtol: float | None = None) -> np.ndarray:
        if self.pardiso is not None:
            return self.pardiso.solve(K, b, times)
        stats = self.solver.linear.stats
        k, n_back = len(stats.factorization_s), stats.back_substitutions
        t0 = time.perf_counter()
        x = self.solver.linear.solve(K, b, rtol)
        elapsed = time.perf_counter() - t0
        times["back_substitutions"] += stats.back_substitutions - n_back
        if len(stats.factorization_s) > k:  # a factorization (and its back substitution)
            times["factorization"].append(stats.factorization_s[k])
            times["back_substitution"].append(elapsed - stats.factorization_s[k])
        else:  # preconditioned CG with the last factorization
            times["krylov"].append(elapsed)
        return x

    def reaction(self) -> float:
        r = self.system.reactions(self.u, _load(TEMPERATURE, self.s))
        return float(r[self.mesh.nodes_of("xmax"), 0].sum())


class FelupeCube:
    """The benchmark on FElupe's ``SolidBody`` assembly and a PARDISO solve."""

    code = "felupe"

    def __init__(self, n: int, mesh_file: str | None, material: str, solver: str,
                 threads: bool = False):
        import felupe as fem

        if mesh_file:
            data = np.load(mesh_file)
            points, cells = data["points"], data["cells"]
        else:  # standalone: the same structured mesh from hydrofold's generator
            from hydrofold.mesh import box

            m = box(1.0, 1.0, 1.0, n, n, n, "hexahedron")
            points, cells = m.points, m.cells
        self.fem = fem
        self.points = np.array(points, float)
        mesh = fem.Mesh(np.array(points, float), np.array(cells, np.int64), "hexahedron")
        region = fem.RegionHexahedron(mesh)  # 2x2x2 Gauss
        self.field = fem.FieldContainer([fem.Field(region, dim=3)])
        # only u_x is prescribed on x = 1 (FIELD-NOTES: a Boundary value applies to every
        # component not skipped)
        bounds = {"clamp": fem.Boundary(self.field[0], fx=0.0),
                  "pull": fem.Boundary(self.field[0], fx=1.0, skip=(0, 1, 1))}
        self.dof0, self.dof1 = fem.dof.partition(self.field, bounds)
        self.pull_x = 3 * np.flatnonzero(np.isclose(points[:, 0], 1.0))
        self.n_free = int(self.dof1.size)
        self.umat = make_felupe_material(material)
        self.solid = fem.SolidBody(self.umat, self.field)
        self.threads = threads
        self.solver_name = solver
        self.pardiso = ScipySpsolve() if solver == "scipy-spsolve" else \
            Pardiso(11 if solver == "pypardiso-spsolve" else 2,
                    reuse=solver != "pypardiso-spsolve",
                    hydrofold_iparm=solver == "pardiso-spd-hydrofold")
        self.s = 0.0
        self.extra_times: dict = {"partition": []}
        self.material_path = material + (" (parallel assembly)" if threads else "")
        self.linear_solver = solver

    def _prescribed(self, s: float) -> np.ndarray:
        full = np.zeros(self.field[0].values.size)
        full[self.pull_x] = s * U_END
        return full[self.dof0]

    def warm_up(self):
        r1, K = self.assemble()
        self.solve(K, -r1, {"factorization": [], "back_substitution": [],
                            "back_substitutions": 0})
        self.extra_times["partition"].clear()

    def assemble(self):
        r = self.solid.assemble.vector(self.field, parallel=self.threads)
        K = self.solid.assemble.matrix(parallel=self.threads)
        t0 = time.perf_counter()
        self._r = np.asarray(r.toarray()).ravel()
        _, self._u0, K11, self._K10, _, _, r1 = self.fem.solve.partition(
            self.field, K, self.dof1, self.dof0, self._r)
        if self.solver_name not in ("pypardiso-spsolve", "scipy-spsolve"):
            K11 = sp.triu(K11, format="csr")
        self.extra_times["partition"].append(time.perf_counter() - t0)
        return r1, K11

    def predictor_rhs(self, s_new: float) -> np.ndarray:
        self._du0 = self._prescribed(s_new) - self._u0
        return -(self._r[self.dof1] + self._K10 @ self._du0)

    def apply(self, dx: np.ndarray, s_new: float | None = None):
        values = self.field[0].values.reshape(-1)  # node-major dofs, a view
        if s_new is not None:
            values[self.dof0] += self._du0
            self.s = s_new
        values[self.dof1] += dx

    def solve(self, K, b, times: dict, rtol: float | None = None) -> np.ndarray:
        return self.pardiso.solve(sp.csr_matrix(K), b, times)  # direct: exact

    def reaction(self) -> float:
        return float(self._r[self.pull_x].sum())


def make_felupe_material(name: str):
    """FElupe's material object for W (one of ``FELUPE_MATERIALS``)."""
    import felupe as fem

    if name == "neohooke-compressible":
        return fem.NeoHookeCompressible(mu=MU, lmbda=LMBDA)
    if name == "neohooke-compressible-threads":
        return fem.NeoHookeCompressible(mu=MU, lmbda=LMBDA, parallel=True)
    if name == "hyperelastic-tensortrax":  # needs the optional package tensortrax
        import tensortrax.math as tm

        def neo_hooke_tt(C, mu, lmbda):
            lnJ = tm.log(tm.sqrt(tm.linalg.det(C)))
            return mu / 2 * (tm.trace(C) - 3 - 2 * lnJ) + lmbda / 2 * lnJ**2

        return fem.Hyperelastic(neo_hooke_tt, mu=MU, lmbda=LMBDA)
    if name == "hyperelastic-jax":
        import jax

        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp
        # felupe.constitution.jax's package import needs tensortrax; the class does not
        from felupe.constitution.jax._hyperelastic import Hyperelastic

        def neo_hooke_jax(C, mu, lmbda):
            lnJ = jnp.log(jnp.sqrt(jnp.linalg.det(C)))
            return mu / 2 * (jnp.trace(C) - 3 - 2 * lnJ) + lmbda / 2 * lnJ**2

        return Hyperelastic(neo_hooke_jax, mu=MU, lmbda=LMBDA)
    raise ValueError(f"unknown FElupe material {name!r}; allowed: {', '.join(FELUPE_MATERIALS)}")


# --------------------------------------------------------------------------- one run
def incremental_newton(cube) -> dict:
    """The 5 load steps with the same Newton for either code; returns the result record."""
    # the forcing term of hydrofold's Newton (pure Python, no JAX; FElupe ignores it)
    from hydrofold.solvers.newton import FORCING_MAX, forcing_term

    times: dict = {"assembly": [], "solve": [], "factorization": [], "back_substitution": [],
                   "krylov": [], "back_substitutions": 0}

    def timed_assemble():
        t0 = time.perf_counter()
        out = cube.assemble()
        times["assembly"].append(time.perf_counter() - t0)
        return out

    def timed_solve(K, b, rtol=None):
        t0 = time.perf_counter()
        x = cube.solve(K, b, times, rtol)
        times["solve"].append(time.perf_counter() - t0)
        return x

    iterations = 0
    t_start = time.perf_counter()
    r_f, K = timed_assemble()  # the (trivial) equilibrium at load 0
    for k in range(1, N_STEPS + 1):
        s_new = k / N_STEPS
        # the predictor reuses the residual and tangent of the last equilibrium
        cube.apply(timed_solve(K, cube.predictor_rhs(s_new)), s_new)
        iterations += 1
        reference = norm_before = None
        eta = FORCING_MAX
        for _ in range(MAX_ITERATIONS + 1):
            r_f, K = timed_assemble()
            norm = float(np.linalg.norm(r_f))
            reference = norm if reference is None else reference
            if norm <= RTOL * reference:
                break
            # hydrofold's newton asks an iterative solve for this relative residual (a
            # direct solve is exact: FElupe's and hydrofold's "direct" ignore it)
            eta = forcing_term(norm, norm_before, eta, RTOL * reference)
            norm_before = norm
            cube.apply(timed_solve(K, -r_f, eta))
            iterations += 1
        else:
            raise RuntimeError(f"{cube.code}: load step {k} did not converge in "
                               f"{MAX_ITERATIONS} iterations")
    wall = time.perf_counter() - t_start
    return {"code": cube.code, "n": None, "newton_iterations": iterations,
            "assembly_s_per_iter": float(np.median(times["assembly"])),
            "solve_s_per_iter": float(np.median(times["solve"])),
            "factorization_s": float(np.median(times["factorization"])),
            "back_substitution_s": float(np.median(times["back_substitution"])),
            "krylov_s": float(np.median(times["krylov"])) if times["krylov"] else 0.0,
            "krylov_solves": len(times["krylov"]),
            "factorizations": len(times["factorization"]),
            "back_substitutions": times["back_substitutions"],
            "total_s": wall,
            "peak_memory_mb": peak_rss_mb(), "reaction_x": cube.reaction(),
            "n_free_dofs": cube.n_free, "wall_s": wall,
            "extra_s_per_iter": {k: float(np.median(v)) for k, v in cube.extra_times.items()
                                 if v},
            "material_path": cube.material_path, "linear_solver": cube.linear_solver}


# --------------------------------------------------------------------------- studies
def _median_time(fn, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return float(np.median(samples))


def _stretched(points: np.ndarray) -> np.ndarray:
    """A smooth admissible test displacement (n_nodes, 3): 20 % stretch along x with a
    lateral contraction and a twist, so that F varies between quadrature points."""
    x, y, z = points.T
    return np.stack([0.2 * x, -0.05 * y + 0.05 * x * (z - 0.5),
                     -0.05 * z - 0.05 * x * (y - 0.5)], axis=1)


def compare_felupe(n: int, repeats: int = 5):
    """Median assembly time of FElupe's material paths, and its PARDISO variants, at n."""
    print(f"FElupe at n = {n}: assembly (vector + matrix + partition) at a deformed state")
    ref = None
    for material in FELUPE_MATERIALS:
        for threads in (False, True):
            try:
                cube = FelupeCube(n, None, material, "pardiso-spd", threads)
            except ImportError as exc:
                print(f"  {material:<32} unavailable here ({exc})")
                break
            cube.field[0].values[:] = _stretched(cube.points)
            r1, K = cube.assemble()  # compiles the JAX variant
            t = _median_time(cube.assemble, repeats)
            ref = ref or (r1, K)
            diff = max(np.abs(r1 - ref[0]).max(), abs(K - ref[1]).max())
            print(f"  {material:<32} threads={threads!s:<5} {t:8.4f} s   "
                  f"max |difference| to the first {diff:.1e}")
    print(f"FElupe at n = {n}: linear solvers on the free-free tangent (factorisation, "
          "back substitution, total)")
    for solver in FELUPE_SOLVERS:
        cube = FelupeCube(n, None, DEFAULT_FELUPE_MATERIAL, solver)
        cube.field[0].values[:] = _stretched(cube.points)
        r1, K = cube.assemble()
        times: dict = {"factorization": [], "back_substitution": [], "back_substitutions": 0}
        total = _median_time(lambda: cube.solve(K, -r1, times), repeats)
        print(f"  {solver:<24} {np.median(times['factorization']):8.4f} "
              f"{np.median(times['back_substitution']):8.4f} {total:8.4f} s")


def profile(n: int, repeats: int = 5):
    """Where the time of one hydrofold ``gradient_and_tangent`` goes (and FElupe's, by
    stage), at a deformed state of the n x n x n cube."""
    from hydrofold._jax import jax
    from hydrofold.assembly import cpu

    cube = HydrofoldCube(n)
    system = cube.system
    u = _stretched(cube.mesh.points).ravel()
    cube.u = u
    cube.warm_up()
    grp = system.elastic.groups[0]
    pat = system.elastic.pattern("upper")
    pos_a, pos_b = grp.pos["upper"]
    n_cells = grp.cells.size

    from hydrofold.assembly.qp import make_kernels
    from hydrofold.materials import neo_hookean_energy, positive_jacobian

    def kernel_args():  # as gradient_and_tangent calls the kernels (cells padded to a bucket)
        return system.elastic._call_args(grp, u, TEMPERATURE)

    invariants, _, params = kernel_args()
    F = grp.F_buffer.copy()
    D = np.asarray(grp.kernels.derivatives(invariants, TEMPERATURE, params))[:n_cells]
    P = np.empty(F.shape)
    # the general path in F, for comparison: JAX P and the 9x9 A at every quadrature point
    general = make_kernels(neo_hookean_energy, positive_jacobian, 3)
    n_pad = invariants.shape[0]
    F_dev = jax.device_put(np.concatenate([F, np.broadcast_to(np.eye(3), (n_pad - n_cells,)
                                                                + F.shape[1:])]))
    P_F, A = general.stress_tangent(F_dev, TEMPERATURE, params)
    P_np, A_np = np.asarray(P_F)[:n_cells], np.asarray(A)[:n_cells]
    r = np.zeros(system.n_dofs)
    data = np.zeros(pat.nnz)

    def whole():
        system._last = system.elastic._last_tangent = None  # not the cached answer
        system.gradient_and_tangent(u, _load(TEMPERATURE, 1.0), False, "upper")

    def action():
        system.elastic._last_qp_tangents = None
        system.tangent_action(u, TEMPERATURE, u)

    stages = [
        ("F and its invariants (numba)", kernel_args),
        ("JAX derivatives of w in (I1, I2, J)",
         lambda: np.asarray(grp.kernels.derivatives(invariants, TEMPERATURE, params))),
        ("P, A by the chain rule + contraction + scatter (numba)",
         lambda: cpu.isotropic_tangent_into(grp.blocks, F, D, grp.cell_dofs, pos_a, pos_b,
                                            data, r)),
        ("  for comparison, P alone + residual alone",
         lambda: (cpu.isotropic_stress(F, D, P),
                  cpu.residual_into(grp.dNdX, grp.dV, P, grp.cell_dofs, r, grp.color_order,
                                    grp.color_ptr))),
        ("np.zeros(nnz) + CSR wrapper", lambda: pat.matrix(np.zeros(pat.nnz))),
        ("whole gradient_and_tangent", whole),
        ("energy (the line search's evaluation)", lambda: system.energy(u, TEMPERATURE)),
        ("tangent_action (the Dirichlet predictor's K du)", action),
        ("for comparison, the path in F: JAX P and A",
         lambda: jax.block_until_ready(general.stress_tangent(F_dev, TEMPERATURE, params))),
        ("for comparison, the path in F: contraction of A",
         lambda: cpu.tangent_into(grp.blocks, A_np, P_np, grp.cell_dofs, pos_a, pos_b, data,
                                  r)),
    ]
    print(f"hydrofold at n = {n} ({n_cells} cells, kernels on {n_pad}, "
          f"{system.n_free} free dofs, {grp.color_ptr.size - 1} colours), medians of "
          f"{repeats}:")
    for label, fn in stages:
        print(f"  {label:<54} {_median_time(fn, repeats):8.4f} s")
    fe = FelupeCube(n, None, DEFAULT_FELUPE_MATERIAL, DEFAULT_FELUPE_SOLVER)
    fe.field[0].values[:] = _stretched(fe.points)
    fe.assemble()
    solid = fe.solid
    print(f"FElupe ({DEFAULT_FELUPE_MATERIAL}) at n = {n}:")
    fe_stages = [
        ("assemble.vector (F, P, integral form, COO -> CSR)",
         lambda: solid.assemble.vector(fe.field)),
        ("  of which F (field.extract)", lambda: fe.field.extract()),
        ("assemble.matrix (A, integral form, COO -> CSR)", lambda: solid.assemble.matrix()),
        ("whole assembly (vector + matrix + partition)", fe.assemble),
    ]
    for label, fn in fe_stages:
        print(f"  {label:<50} {_median_time(fn, repeats):8.4f} s")
    print(f"  {'  of which partition K11, K10 + triu':<50} "
          f"{np.median(fe.extra_times['partition']):8.4f} s")


def cross_check(n: int):
    """The benchmark through each code's own driver: hydrofold's ``simulate`` and FElupe's
    ``newtonraphson`` (its own convergence test, tol=1e-10), against the loop used here."""
    import felupe as fem
    import pypardiso
    from hydrofold.solvers import ContinuationOptions, NewtonOptions, Schedule, simulate

    h = HydrofoldCube(n)
    schedule = Schedule("load", 0.0, 1.0, outputs=[k / N_STEPS for k in range(1, N_STEPS)],
                        steps=ContinuationOptions(initial_step=1 / N_STEPS,
                                                  max_step=1 / N_STEPS))
    res = simulate(h.system.model, schedule, NewtonOptions(tangent="exact", rtol=RTOL))
    h.u, h.s = res.displacement.ravel(), 1.0
    print(f"hydrofold simulate:      reaction {h.reaction():.10f}, iterations "
          f"{sum(st.record.iterations for st in res.steps)}")
    f = FelupeCube(n, None, DEFAULT_FELUPE_MATERIAL, "pypardiso-spsolve")
    iterations = 0
    for k in range(1, N_STEPS + 1):
        out = fem.newtonraphson(items=[f.solid], dof1=f.dof1, dof0=f.dof0,
                                ext0=f._prescribed(k / N_STEPS), solver=pypardiso.spsolve,
                                tol=1e-10, verbose=0)
        f.field, iterations = out.x, iterations + out.iterations
    f._r = np.asarray(f.solid.assemble.vector(f.field).toarray()).ravel()
    print(f"FElupe newtonraphson:    reaction {f.reaction():.10f}, iterations {iterations}")
    for cube in (HydrofoldCube(n), FelupeCube(n, None, DEFAULT_FELUPE_MATERIAL,
                                              DEFAULT_FELUPE_SOLVER)):
        r = incremental_newton(cube)
        print(f"{cube.code + ' (this loop):':<24} reaction {r['reaction_x']:.10f}, "
              f"iterations {r['newton_iterations']}")


def run_worker(args) -> dict:
    """One (code, n) run in this process: build, warm up, solve, report."""
    if args.worker == "hydrofold":
        cube = HydrofoldCube(args.n[0], args.mesh, args.hydrofold_solver,
                             args.hydrofold_method, args.hydrofold_linear)
    else:
        cube = FelupeCube(args.n[0], args.mesh, args.felupe_material, args.felupe_solver[0],
                          args.felupe_threads)
    rss_imports = peak_rss_mb()
    cube.warm_up()
    result = incremental_newton(cube)
    result["n"] = args.n[0]
    result["setup_rss_mb"] = rss_imports
    return result


def run_in_subprocess(code: str, n: int, mesh_file: str, args, felupe_solver: str) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", code, "--n", str(n),
           "--mesh", mesh_file, "--felupe-material", args.felupe_material,
           "--felupe-solver", felupe_solver, "--hydrofold-solver", args.hydrofold_solver,
           "--hydrofold-method", args.hydrofold_method,
           "--hydrofold-linear", args.hydrofold_linear]
    if args.felupe_threads:
        cmd.append("--felupe-threads")
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{code} at n = {n} failed:\n{proc.stderr[-4000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def check_agreement(results: list[dict]) -> list[str]:
    """Failures: hydrofold and FElupe reactions differ by more than AGREEMENT (relative) at
    some n, or n = 10 misses the reference value."""
    failures = []
    by_n: dict = {}
    for r in results:
        by_n.setdefault(r["n"], []).append(r)
    for n, runs in sorted(by_n.items()):
        h = [r["reaction_x"] for r in runs if r["code"] == "hydrofold"]
        for r in runs:
            if r["code"] == "felupe" and h:
                f = r["reaction_x"]
                rel = abs(h[0] - f) / abs(f)
                if not rel <= AGREEMENT:
                    failures.append(f"n = {n}: hydrofold reaction {h[0]:.10f} and FElupe "
                                    f"({r['linear_solver']}) {f:.10f} differ by {rel:.2e} "
                                    f"relative (> {AGREEMENT:g})")
            if n == 10:
                rel = abs(r["reaction_x"] - REACTION_N10) / REACTION_N10
                if not rel <= AGREEMENT:
                    failures.append(f"n = 10: {r['code']} reaction {r['reaction_x']:.10f} "
                                    f"differs from the reference {REACTION_N10} by {rel:.2e} "
                                    "relative")
    return failures


def print_table(results: list[dict]):
    fmt = "{:<28}{:>4}{:>10}{:>7}{:>8}{:>14}{:>12}{:>10}{:>10}{:>14}{:>10}"
    print(fmt.format("code (solver)", "n", "free dofs", "iters", "factor", "assembly/it s",
                     "solve/it s", "factor s", "peak MiB", "reaction_x", "total s"))
    for r in results:
        label = r["code"] if r["code"] == "hydrofold" else f"felupe ({r['linear_solver']})"
        print(fmt.format(label, r["n"], r["n_free_dofs"], r["newton_iterations"],
                         r["factorizations"],
                         f"{r['assembly_s_per_iter']:.4f}", f"{r['solve_s_per_iter']:.4f}",
                         f"{r['factorization_s']:.4f}", f"{r['peak_memory_mb']:.0f}",
                         f"{r['reaction_x']:.8f}", f"{r['total_s']:.2f}"))
    print()
    for r in results:
        extra = ", ".join(f"{k} {v:.4f} s" for k, v in r["extra_s_per_iter"].items())
        print(f"{r['code']:<10} n = {r['n']}: {r['material_path']}; {r['linear_solver']}; "
              f"back substitution {r['back_substitution_s']:.4f} s, "
              f"{r['factorizations']} factorizations, {r['back_substitutions']} back "
              f"substitutions, {r['krylov_solves']} Krylov solves of {r['krylov_s']:.4f} s, "
              f"{extra}")
    print("\nratios of the medians per iteration (assembly + solve) and of the totals:")
    by_n: dict = {}
    for r in results:
        by_n.setdefault(r["n"], []).append(r)
    for n, runs in sorted(by_n.items()):
        h = next(r for r in runs if r["code"] == "hydrofold")
        a_h, s_h = h["assembly_s_per_iter"], h["solve_s_per_iter"]
        print(f"  n = {n}: hydrofold assembly / hydrofold solve = {a_h / s_h:.3f}")
        for f in (r for r in runs if r["code"] == "felupe"):
            a_f, s_f = f["assembly_s_per_iter"], f["solve_s_per_iter"]
            print(f"          felupe ({f['linear_solver']}) per iteration / hydrofold = "
                  f"{(a_f + s_f) / (a_h + s_h):.3f} (assembly {a_f / a_h:.2f}, "
                  f"solve {s_f / s_h:.2f}); total_s / hydrofold total_s = "
                  f"{f['total_s'] / h['total_s']:.2f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, nargs="+", default=[10], help="cells per edge")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--felupe-material", default=DEFAULT_FELUPE_MATERIAL,
                        choices=FELUPE_MATERIALS)
    parser.add_argument("--felupe-solver", nargs="+", default=list(DEFAULT_FELUPE_SOLVERS),
                        choices=FELUPE_SOLVERS,
                        help="FElupe's linear solver(s); FElupe runs once per solver")
    parser.add_argument("--hydrofold-solver", default="hydrofold",
                        choices=["hydrofold", "pardiso-spd"],
                        help="hydrofold's PardisoSolver, or FElupe's pardiso-spd (a what-if)")
    parser.add_argument("--hydrofold-method", default="auto",
                        choices=["auto", "direct", "krylov"],
                        help="hydrofold's [solver] linear_method (Newton-Krylov or not)")
    parser.add_argument("--hydrofold-linear", default="pardiso", choices=["pardiso", "amg"],
                        help="hydrofold's [solver] linear_solver")
    parser.add_argument("--felupe-threads", action="store_true",
                        help="FElupe's threaded assembly (parallel=True)")
    parser.add_argument("--compare-felupe", action="store_true",
                        help="time FElupe's material paths and solvers at the first --n")
    parser.add_argument("--profile", action="store_true",
                        help="break hydrofold's and FElupe's assembly down at the first --n")
    parser.add_argument("--cross-check", action="store_true",
                        help="also solve with hydrofold's simulate and FElupe's newtonraphson")
    parser.add_argument("--worker", choices=["hydrofold", "felupe"], help=argparse.SUPPRESS)
    parser.add_argument("--mesh", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if any(n < 1 for n in args.n):
        parser.error("--n: cells per edge must be >= 1")
    if args.worker:
        print(json.dumps(run_worker(args)))
        return 0
    if args.compare_felupe or args.profile or args.cross_check:
        study = (compare_felupe if args.compare_felupe else profile if args.profile
                 else cross_check)
        study(args.n[0])
        return 0
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.n:
            mesh_file = os.path.join(tmp, f"cube{n}.npz")  # written by the hydrofold run
            runs = [("hydrofold", args.felupe_solver[0])]
            runs += [("felupe", solver) for solver in args.felupe_solver]
            for code, solver in runs:
                results.append(run_in_subprocess(code, n, mesh_file, args, solver))
                print(f"done: {code} n = {n}" + (f" ({solver})" if code == "felupe" else ""),
                      file=sys.stderr)
    failures = check_agreement(results)
    if args.json:
        print(json.dumps({"results": results}))
    else:
        print_table(results)
    for failure in failures:
        print(f"FAILURE: {failure}", file=sys.stderr)
    if not failures and not args.json:
        print(f"\nOK: the reactions agree to {AGREEMENT:g} relative at every n"
              + (f", and at n = 10 with {REACTION_N10}" if 10 in args.n else ""))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
