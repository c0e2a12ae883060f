"""Pixel filters (core.render.sampling) against Cycles' own definitions
(intern/cycles/scene/film.cpp).

Cycles' ``filter_table(type, width)`` multiplies the user's filter width by 3 (Gaussian) or 2
(Blackman-Harris), evaluates ``filter_func_*(x, scaled)`` over |x| <= scaled / 2 and inverts the
CDF; the references below are written from that code, independently of the module.
"""

import math

import numpy as np
import pytest

from core.render.sampling import (
    blackman_harris,
    filter_inverse_cdf,
    filter_offsets,
    filter_support,
    gaussian,
    hash_uniform,
)


def cycles_filter_func(filter_type, v, width):
    """film.cpp's filter_func_* for the table width ``width`` (already scaled)."""
    if filter_type == "BOX":
        return np.ones_like(v)
    if filter_type == "GAUSSIAN":
        v = v * (6.0 / width)
        return np.exp(-2.0 * v * v)
    v = 2.0 * np.pi * (v / width + 0.5)
    return 0.35875 - 0.48829 * np.cos(v) + 0.14128 * np.cos(2 * v) - 0.01168 * np.cos(3 * v)


SCALE = {"BOX": 1.0, "GAUSSIAN": 3.0, "BLACKMAN_HARRIS": 2.0}


def cycles_cdf(filter_type, width):
    """CDF of the sample offset (px from the pixel centre) as Cycles' table defines it:
    (xs, cdf) on a fine grid over |x| <= scaled / 2."""
    scaled = SCALE[filter_type] * width
    xs = np.linspace(-scaled / 2, scaled / 2, 200_001)
    f = cycles_filter_func(filter_type, xs, scaled)
    cdf = np.concatenate([[0.0], np.cumsum((f[1:] + f[:-1]) / 2)])
    return xs, cdf / cdf[-1]


def ks_distance(samples, xs, cdf):
    """Kolmogorov-Smirnov distance of the samples' empirical CDF to (xs, cdf)."""
    s = np.sort(np.ravel(samples))
    model = np.interp(s, xs, cdf)
    n = len(s)
    upper = np.arange(1, n + 1) / n - model
    lower = model - np.arange(n) / n
    return max(upper.max(), lower.max())


def test_gaussian_is_cycles_filter_func_gaussian_of_three_widths():
    for width in (0.5, 1.5, 2.5):
        x = np.linspace(-2 * width, 2 * width, 801)
        inside = np.abs(x) <= 1.5 * width
        expected = np.where(inside, cycles_filter_func("GAUSSIAN", x, 3 * width), 0.0)
        np.testing.assert_allclose(gaussian(x, width), expected, rtol=1e-12, atol=0)
        # a Gaussian of sigma = width / 4, cut at 6 sigma
        sigma = width / 4
        np.testing.assert_allclose(
            gaussian(x[inside], width), np.exp(-0.5 * (x[inside] / sigma) ** 2), rtol=1e-12
        )


def test_blackman_harris_is_cycles_filter_func_of_two_widths():
    for width in (1.0, 1.5, 3.0):
        x = np.linspace(-1.5 * width, 1.5 * width, 601)
        inside = np.abs(x) <= width
        expected = np.where(inside, cycles_filter_func("BLACKMAN_HARRIS", x, 2 * width), 0.0)
        np.testing.assert_allclose(blackman_harris(x, width), expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    "filter_type, width",
    [
        ("GAUSSIAN", 1.5),
        ("GAUSSIAN", 2.5),
        ("GAUSSIAN", 0.7),
        ("BLACKMAN_HARRIS", 1.5),
        ("BOX", 1.0),
    ],  # fmt: skip
)
def test_sampled_offsets_follow_the_filter(filter_type, width):
    xs, cdf = cycles_cdf(filter_type, width)
    # plain (unstratified) uniforms: the distribution alone
    u = hash_uniform(np.arange(100_000), stream=5)
    offsets = filter_inverse_cdf(u, filter_type, width)
    assert ks_distance(offsets, xs, cdf) < 0.006  # KS 1 % critical value at 1e5: 0.0052
    # the camera's stratified sample set: both axes, far closer than random
    camera = filter_offsets(4096, filter_type, width, seed=3) - 0.5
    for axis in (0, 1):
        assert ks_distance(camera[:, axis], xs, cdf) < 0.005


@pytest.mark.parametrize("width", [0.5, 1.5, 2.5])
def test_gaussian_offsets_match_the_closed_form_cdf(width):
    """Truncated normal, sigma = width / 4, cut at +-1.5 width: the CDF in closed form."""
    sigma, cut = width / 4, 1.5 * width

    def phi(t):
        return 0.5 * (1 + math.erf(t / (sigma * math.sqrt(2))))

    u = (np.arange(20_000) + 0.5) / 20_000
    offsets = filter_inverse_cdf(u, "GAUSSIAN", width)
    model = np.array([(phi(x) - phi(-cut)) / (phi(cut) - phi(-cut)) for x in offsets])
    assert np.abs(model - u).max() < 1e-4
    assert abs(np.std(offsets) - sigma) < 1e-3 * sigma


def test_edge_coverage_matches_what_cycles_renders():
    """Coverage of the pixel whose centre lies 0.5 px outside a straight edge = P(offset < -0.5),
    measured from Cycles 5.0.1 (alpha of an orthographic half-plane, 8192 samples per pixel:
    Blackman-Harris 1.5 -> 0.1185, Gaussian 1.5 -> 0.0913, Box 1.0 -> 0). Half-width readings
    of the filter width give 0.006 (Blackman-Harris) and 0.00003 (Gaussian)."""
    u = (np.arange(100_000) + 0.5) / 100_000
    for filter_type, width, cycles in [
        ("BLACKMAN_HARRIS", 1.5, 0.1185),
        ("GAUSSIAN", 1.5, 0.0913),
        ("BOX", 1.0, 0.0),
    ]:
        covered = np.mean(filter_inverse_cdf(u, filter_type, width) < -0.5)
        assert abs(covered - cycles) < 0.01, (filter_type, covered)


@pytest.mark.parametrize("filter_type", ["GAUSSIAN", "BLACKMAN_HARRIS", "BOX"])
@pytest.mark.parametrize("width", [0.25, 1.5, 2.5])
def test_offsets_stay_within_the_support(filter_type, width):
    support = filter_support(filter_type, width)
    assert support == pytest.approx(SCALE[filter_type] * width / 2)
    offsets = filter_offsets(1024, filter_type, width, seed=1) - 0.5
    assert np.all(np.abs(offsets) <= support)
    edges = filter_inverse_cdf(np.array([0.0, 1.0 - 2.0**-53]), filter_type, width)
    assert np.all(np.abs(edges) <= support)
    assert edges[0] == pytest.approx(-support) and edges[1] == pytest.approx(support)


def test_offsets_are_deterministic_per_seed():
    a = filter_offsets(64, "GAUSSIAN", 1.5, seed=7)
    b = filter_offsets(64, "GAUSSIAN", 1.5, seed=7)
    c = filter_offsets(64, "GAUSSIAN", 1.5, seed=8)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.shape == (64, 2)
    np.testing.assert_array_equal(filter_offsets(1, "GAUSSIAN", 1.5, seed=7), [[0.5, 0.5]])


def test_unknown_filter_is_named():
    with pytest.raises(ValueError, match=r"'BLACKMAN_HARRIS', 'GAUSSIAN', 'BOX'.*'MITCHELL'"):
        filter_inverse_cdf(np.array([0.5]), "MITCHELL", 1.5)
