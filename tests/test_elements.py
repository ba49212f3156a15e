"""Reference elements and quadrature."""

import numpy as np
import pytest

from hydrofold.fem.elements import ELEMENT_TYPES, get_element
from hydrofold.fem.quadrature import simplex_rule, tensor_rule

ALL = ELEMENT_TYPES + ("line", "line3")


def _random_points(el, n=7, seed=0):
    rng = np.random.default_rng(seed)
    if el.shape == "cube":
        return rng.uniform(-1, 1, size=(n, el.dim))
    x = rng.dirichlet(np.ones(el.dim + 1), size=n)
    return x[:, 1:]


@pytest.mark.parametrize("name", ALL)
def test_partition_of_unity_and_delta(name):
    el = get_element(name)
    xi = _random_points(el)
    assert np.allclose(el.shape_functions(xi).sum(axis=1), 1.0, atol=1e-13)
    assert np.allclose(el.shape_gradients(xi).sum(axis=1), 0.0, atol=1e-12)
    assert np.allclose(el.shape_functions(el.nodes), np.eye(el.n_nodes), atol=1e-12)


@pytest.mark.parametrize("name", ALL)
def test_gradients_match_finite_differences(name):
    el = get_element(name)
    xi = _random_points(el, 3, seed=1)
    h = 1e-6
    grad = el.shape_gradients(xi)
    for d in range(el.dim):
        e = np.zeros(el.dim)
        e[d] = h
        fd = (el.shape_functions(xi + e) - el.shape_functions(xi - e)) / (2 * h)
        assert np.allclose(fd, grad[:, :, d], atol=1e-8)


@pytest.mark.parametrize("name", ALL)
def test_reproduces_its_polynomial_space(name):
    # interpolating x^a y^b of the element's own space at the nodes reproduces it exactly
    el = get_element(name)
    xi = _random_points(el, 5, seed=2)
    N = el.shape_functions(xi)
    for e in el.exponents:
        f_nodes = np.prod(el.nodes ** e, axis=1)
        exact = np.prod(xi ** e, axis=1)
        assert np.allclose(N @ f_nodes, exact, atol=1e-12)


def _monomial_integral_cube(e):
    return np.prod([0.0 if k % 2 else 2.0 / (k + 1) for k in e])


def _monomial_integral_simplex(e):
    from math import factorial
    dim = len(e)
    return np.prod([factorial(k) for k in e]) / factorial(sum(e) + dim)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_gauss_exact_to_declared_degree(n, dim):
    rule = tensor_rule(n, dim)
    from itertools import product
    for e in product(range(2 * n), repeat=dim):  # each exponent up to 2n - 1
        val = np.sum(rule.weights * np.prod(rule.points ** np.array(e), axis=1))
        assert val == pytest.approx(_monomial_integral_cube(e), abs=1e-13)
    # and not exact beyond it (the test can fail)
    e = (2 * n,) + (0,) * (dim - 1)
    val = np.sum(rule.weights * rule.points[:, 0] ** (2 * n))
    assert abs(val - _monomial_integral_cube(e)) > 1e-6


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("dim", [2, 3])
def test_simplex_rules_exact_to_declared_degree(degree, dim):
    from itertools import product
    rule = simplex_rule(degree, dim)
    for e in product(range(degree + 1), repeat=dim):
        if sum(e) > degree:
            continue
        val = np.sum(rule.weights * np.prod(rule.points ** np.array(e), axis=1))
        assert val == pytest.approx(_monomial_integral_simplex(e), rel=1e-12, abs=1e-14)
