import numpy as np
import pytest

from hydrofold._jax import jnp


def neo_hookean_W(F, T, p):
    """Independent copy of the compressible neo-Hookean energy (test oracle)."""
    J = jnp.linalg.det(F)
    lnJ = jnp.log(J)
    return (0.5 * p["shear_modulus"] * (jnp.sum(F * F) - 3 - 2 * lnJ)
            + 0.5 * p["lame_lambda"] * lnJ**2)


def distort(mesh, amplitude=0.15, seed=0):
    """Move interior nodes randomly (a distorted mesh with straight boundary), keeping the
    mid-side nodes of quadratic cells at the middle of their moved corners."""
    from hydrofold.mesh import Mesh, boundary_facets

    rng = np.random.default_rng(seed)
    pts = mesh.points.copy()
    boundary = np.unique(mesh.facet_nodes(boundary_facets(mesh)))
    interior = np.setdiff1d(np.arange(mesh.n_nodes), boundary)
    h = np.min(np.ptp(mesh.points, axis=0)) / max(4, round(mesh.n_cells ** (1 / mesh.dim)))
    pts[interior] += amplitude * h * rng.uniform(-1, 1, size=(interior.size, mesh.dim))
    el = mesh.element
    if el.degree == 2:
        # re-centre every non-corner node on its cell's (iso)parametric position
        corner_el_name = {"quad8": "quad", "quad9": "quad", "triangle6": "triangle",
                          "hexahedron20": "hexahedron", "hexahedron27": "hexahedron",
                          "tetra10": "tetra"}[mesh.cell_type]
        from hydrofold.fem.elements import get_element
        lin = get_element(corner_el_name)
        Nl = lin.shape_functions(el.nodes[el.n_corners:])
        for c in mesh.cells:
            pts[c[el.n_corners:]] = Nl @ pts[c[: el.n_corners]]
    return Mesh(pts, mesh.cells, mesh.cell_type, mesh.cell_regions, mesh.facet_regions,
                mesh.node_regions)


@pytest.fixture
def nh_params():
    return {"shear_modulus": 1.0, "lame_lambda": 10.0}
