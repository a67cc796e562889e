"""Loops as Fourier series (tier 1: exact representations; tier 2: conversions).

References: [G] the seed paper, eq. 9 (red loop) and eqs. 11a-b (black loop).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from magswim.geometry import Loop, black_loop, paper_loop, red_loop, resolve_loop

S = np.linspace(0, 2 * np.pi, 97)


def test_red_loop_is_paper_eq9():
    """[G] eq. 9: theta_1 = 0.35 sin(wt - 1.817), theta_2 = 0.53 sin(wt - 0.7186)."""
    p = red_loop().theta(S)
    assert np.allclose(p[:, 0], 0.35 * np.sin(S - 1.817), atol=1e-15)
    assert np.allclose(p[:, 1], 0.53 * np.sin(S - 0.7186), atol=1e-15)


def test_black_loop_is_paper_eq11():
    """[G] eqs. 11a-b, written out term by term."""
    p = black_loop().theta(S)
    c, s = np.cos(S), np.sin(S)
    q = math.pi / 4
    t1 = 0.5 * c * math.cos(q) - 0.25 * s * math.sin(q) + 5 * math.pi / 4
    t2 = 0.5 * c * math.sin(q) + 0.25 * s * math.cos(q) + 3 * math.pi / 4
    assert np.allclose(p[:, 0], t1, atol=1e-15)
    assert np.allclose(p[:, 1], t2, atol=1e-15)


def test_derivatives_exact():
    lp = Loop(np.array([0.1, 0.2]), [[0.5, 0.1], [0.05, -0.08]], [[0.05, 0.35], [0.06, 0.02]])
    h = 1e-5
    fd = (lp.theta(S + h) - lp.theta(S - h)) / (2 * h)
    assert np.max(np.abs(fd - lp.dtheta(S))) < 1e-9
    fd2 = (lp.dtheta(S + h) - lp.dtheta(S - h)) / (2 * h)
    assert np.max(np.abs(fd2 - lp.d2theta(S))) < 1e-9


def test_polar_expansion_exact():
    """Loop.polar expands r(s) (cos s, sin s) exactly into harmonics k +- 1."""
    rc, rs = [0.4, 0.1, 0.0, 0.07], [0.0, 0.05, -0.03]
    lp = Loop.polar((1.0, -2.0), rc, rs)
    r = 0.4 + 0.1 * np.cos(S) + 0.07 * np.cos(3 * S) + 0.05 * np.sin(2 * S) - 0.03 * np.sin(3 * S)
    ref = np.array([1.0, -2.0]) + r[:, None] * np.stack([np.cos(S), np.sin(S)], -1)
    assert np.max(np.abs(lp.theta(S) - ref)) < 1e-14


def test_from_samples_and_callable_exact_for_band_limited():
    lp = Loop(np.array([0.3, -0.2]), [[0.5, 0.1], [0.0, 0.2]], [[0.1, 0.3], [0.05, 0.0]])
    back = Loop.from_samples(lp.samples(32))
    assert np.max(np.abs(back.theta(S) - lp.theta(S))) < 1e-14
    cb = Loop.from_callable(lp.theta)
    assert cb.n_modes == 2
    assert np.max(np.abs(cb.theta(S) - lp.theta(S))) < 1e-13


def test_from_callable_smooth_non_polynomial():
    """exp(cos s) is entire: the adaptive FFT resolves it to ~1e-13."""
    def f(s):
        return np.stack([np.exp(np.cos(s)) - 1, 0.3 * np.sin(s) / (1.5 + np.cos(s))], -1)

    lp = Loop.from_callable(f)
    assert np.max(np.abs(lp.theta(S) - f(S))) < 1e-12


def test_signed_area():
    """Exact area formula vs the shoelace sum; orientation sign."""
    e = Loop.ellipse((1.0, 2.0), (0.5, 0.25), 0.7)
    assert e.signed_area() == pytest.approx(math.pi * 0.5 * 0.25, rel=1e-14)
    assert e.reversed().signed_area() == pytest.approx(-math.pi * 0.125, rel=1e-14)
    lp = Loop.polar((0, 0), [0.4, 0.0, 0.0, 0.1])

    def shoe(n):
        p = lp.samples(n)
        return 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])

    # The inscribed n-gon's area is A + c2/n^2 + c4/n^4 + ... (even powers: the chord sum is odd
    # in the step); at n = 4000 the 1/n^2 term alone is 7.5e-7 relative. Richardson over
    # n = 2000, 4000 removes it; the O(1/n^4) remainder is estimated against the n = 1000, 2000
    # extrapolation (16x larger): 3.2e-12 relative here, asserted below 1e-11, and the
    # tolerance is 10x that bound.
    a1, a2, a4 = shoe(1000), shoe(2000), shoe(4000)
    r2, r4 = (4 * a2 - a1) / 3, (4 * a4 - a2) / 3
    assert abs(r4 - r2) / 15 < 1e-11 * abs(r4)
    assert lp.signed_area() == pytest.approx(r4, rel=1e-10)


def test_transformations():
    e = Loop.ellipse((1.0, 2.0), (0.5, 0.25), 0.7)
    assert np.allclose(e.shifted((0.1, 0.1)).theta(S), e.theta(S) + 0.1)
    assert np.allclose(e.swapped().theta(S), e.theta(S)[:, ::-1])
    assert np.allclose(e.reversed().theta(S), e.theta(-S))
    assert np.allclose(e.phase_shifted(0.3).theta(S), e.theta(S + 0.3), atol=1e-15)


def test_file_roundtrip(tmp_path):
    lp = black_loop()
    pj = tmp_path / "loop.json"
    pj.write_text(json.dumps(lp.to_dict()))
    assert np.allclose(Loop.from_file(pj).theta(S), lp.theta(S))
    pc = tmp_path / "loop.csv"
    np.savetxt(pc, lp.samples(64), delimiter=",", header="theta1,theta2")
    assert np.max(np.abs(resolve_loop(str(pc)).theta(S) - lp.theta(S))) < 1e-13
    # with a time column (closed, non-uniform spacing): periodic spline, accuracy ~1e-6
    t = np.sort(np.concatenate([[0.0, 1.0], np.random.default_rng(0).uniform(0, 1, 300)]))
    data = np.column_stack([t, lp.theta(2 * np.pi * t)])
    pt = tmp_path / "loop_t.csv"
    np.savetxt(pt, data, delimiter=",")
    assert np.max(np.abs(Loop.from_file(pt).theta(S) - lp.theta(S))) < 1e-5


def test_resolve_loop_and_errors(tmp_path):
    assert resolve_loop("red").label == "red"
    assert paper_loop("black").label == "black"
    assert resolve_loop(black_loop().to_dict()).n_modes == 1
    with pytest.raises(ValueError, match="loop must be"):
        paper_loop("green")
    with pytest.raises(ValueError, match="existing file"):
        resolve_loop("no/such/file.csv")
    with pytest.raises(ValueError, match="harmonic"):
        Loop(np.zeros(2), np.zeros((1, 2)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="center"):
        Loop(np.zeros(3), [[1.0, 0.0]], [[0.0, 1.0]])
    with pytest.raises(ValueError, match="samples"):
        Loop.from_samples(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="finite"):
        Loop.ellipse((np.nan, 0.0), (1.0, 1.0))
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3,4\n5,6,7,8\n")
    with pytest.raises(ValueError, match="expected"):
        Loop.from_file(bad)
