"""The density filter of a per-cell design field at 3D size: build, apply, differentiate.

A structured hex grid of ``nx x ny x nz`` unit cells (default 100 x 100 x 10 = 100,000 cells);
its centroids are filtered by the cone filter of radius ``--radius`` cell sizes
(:func:`hydrofold.design.variables.cone_filter`, what ``CellField(filter_radius=...)`` uses).
Timed, best of ``--repeat``:

- build: the KD-tree pairs, the weights and the row-normalised CSR matrix;
- apply: the forward map ``rho_f = W rho``;
- transpose: the adjoint's chain ``g_rho = W^T g`` (what ``DesignProblem._gradient`` does);
- differentiate: forward, a SIMP modulus ``E(rho_f)`` and its JAX vector-Jacobian product at the
  filtered densities, then the transpose product: the whole chain of a design gradient
  through the filter;
- the same chain with the filter as a ``jax.experimental.sparse.BCOO`` matrix inside one
  ``jax.vjp`` (jitted, warm), to compare;

peak memory of the build and apply by ``tracemalloc`` (NumPy's and SciPy's Python-visible
buffers) and the process's maximum resident set, and ``nnz``. ``--scaling`` repeats the build
at 1/8, 1/4, 1/2 and all of the cells to show memory per cell is constant. Run
``python benchmarks/filter.py`` (a few seconds); ``--json`` prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
import tracemalloc

import numpy as np

from hydrofold._jax import jax, jnp
from hydrofold.design.variables import cone_filter


def centroids(nx: int, ny: int, nz: int) -> np.ndarray:
    x, y, z = np.meshgrid(np.arange(nx) + 0.5, np.arange(ny) + 0.5, np.arange(nz) + 0.5,
                          indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)


def best(f, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def simp(rho):
    return 0.05 + (3.0 - 0.05) * rho ** 3


def measure(nx: int, ny: int, nz: int, radius: float, repeat: int, bcoo: bool) -> dict:
    c = centroids(nx, ny, nz)
    n = c.shape[0]
    build = best(lambda: cone_filter(c, radius), repeat)  # untraced: tracing costs time
    tracemalloc.start()
    W = cone_filter(c, radius)
    _, peak_build = tracemalloc.get_traced_memory()
    rng = np.random.default_rng(0)
    rho = rng.uniform(0.0, 1.0, n)
    weights = rng.standard_normal(n)
    tracemalloc.reset_peak()
    base, _ = tracemalloc.get_traced_memory()
    rho_f = W @ rho
    g = W.T @ weights
    _, peak_apply = tracemalloc.get_traced_memory()
    peak_apply -= base
    tracemalloc.stop()
    del g
    WT = W.T.tocsr()  # what ``W.T @ g`` costs once the transpose is formed; timed both ways
    out = dict(cells=n, radius=radius, nnz=int(W.nnz), nnz_per_row=W.nnz / n,
               build_s=build, peak_build_MB=peak_build / 2**20,
               peak_apply_MB=peak_apply / 2**20,
               matrix_MB=(W.data.nbytes + W.indices.nbytes + W.indptr.nbytes) / 2**20)
    out["apply_s"] = best(lambda: W @ rho, repeat)
    out["transpose_s"] = best(lambda: W.T @ weights, repeat)
    out["transpose_csr_s"] = best(lambda: WT @ weights, repeat)

    # the design gradient's chain: d/d rho of sum(weights * E(W rho)) (exact: a linear filter)
    def chain():
        rf = W @ rho
        value, vjp = jax.vjp(simp, jnp.asarray(rf))
        g = np.asarray(vjp(jnp.asarray(weights))[0])
        return float(jnp.vdot(value, weights)), W.T @ g
    chain()  # compile
    out["differentiate_s"] = best(chain, repeat)
    value, grad = chain()
    if bcoo:
        from jax.experimental import sparse as jsparse  # optional comparison only

        Wb = jsparse.BCOO.from_scipy_sparse(W)
        w_j = jnp.asarray(weights)

        @jax.jit
        def objective(r):
            return jnp.vdot(simp(Wb @ r), w_j)
        grad_fn = jax.jit(jax.value_and_grad(objective))
        r_j = jnp.asarray(rho)
        vb, gb = grad_fn(r_j)
        jax.block_until_ready(gb)
        out["bcoo_differentiate_s"] = best(lambda: jax.block_until_ready(grad_fn(r_j)), repeat)
        out["bcoo_vs_scipy_max_diff"] = float(np.max(np.abs(np.asarray(gb) - grad)))
        t0 = time.perf_counter()
        Wb2 = jsparse.BCOO.from_scipy_sparse(W)
        jax.block_until_ready(Wb2.data)
        out["bcoo_convert_s"] = time.perf_counter() - t0
    out["row_sum_error"] = float(np.max(np.abs(np.asarray(W.sum(axis=1)).ravel() - 1.0)))
    out["filtered_range"] = [float(rho_f.min()), float(rho_f.max())]
    out["max_rss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, nargs=3, default=[100, 100, 10], metavar=("NX", "NY", "NZ"))
    ap.add_argument("--radius", type=float, default=2.0, help="filter radius in cell sizes")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-bcoo", action="store_true", help="skip the BCOO comparison")
    ap.add_argument("--scaling", action="store_true",
                    help="also build at 1/8, 1/4, 1/2 of the cells (memory per cell)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    nx, ny, nz = args.grid
    rows = []
    if args.scaling:
        for k in (8, 4, 2):
            rows.append(measure(nx // k, ny, nz, args.radius, args.repeat, False))
    rows.append(measure(nx, ny, nz, args.radius, args.repeat, not args.no_bcoo))
    if args.json:
        print(json.dumps(rows if args.scaling else rows[-1]))
        return
    for r in rows:
        print(f"{r['cells']:,} cells, radius {r['radius']:g}: nnz {r['nnz']:,} "
              f"({r['nnz_per_row']:.1f} a row, {r['matrix_MB']:.1f} MB CSR)")
        print(f"  build {r['build_s']:.3f} s, peak {r['peak_build_MB']:.1f} MB traced "
              f"({r['peak_build_MB'] * 2**20 / r['cells']:.0f} B a cell)")
        print(f"  apply W rho {r['apply_s'] * 1e3:.2f} ms, transpose W^T g "
              f"{r['transpose_s'] * 1e3:.2f} ms (pre-transposed CSR "
              f"{r['transpose_csr_s'] * 1e3:.2f} ms), forward + transpose allocate "
              f"{r['peak_apply_MB']:.1f} MB")
        print(f"  forward + SIMP vjp + transpose (scipy) {r['differentiate_s'] * 1e3:.2f} ms")
        if "bcoo_differentiate_s" in r:
            print(f"  the same chain as a jitted BCOO value_and_grad {r['bcoo_differentiate_s'] * 1e3:.2f} ms "
                  f"(conversion {r['bcoo_convert_s'] * 1e3:.1f} ms), gradients agree to "
                  f"{r['bcoo_vs_scipy_max_diff']:.1e}")
        print(f"  rows sum to 1 within {r['row_sum_error']:.1e}; max RSS {r['max_rss_MB']:.0f} MB")


if __name__ == "__main__":
    main()
