"""The paper's loops end to end (tier 3: claims of the seed paper, sec. IV).

References
----------
* [G] Grover et al., "Trajectory Generation for Millimeter Scale Ferromagnetic Swimmers: Theory
  and Experiments": red loop eq. 9 (Fig. 3, "translation in X_w"), its control eq. 12 with the
  discontinuity at theta_1 = theta_2, filtered to B = (1, sin wt) (eq. 13); black loop eqs.
  11a-b, "it indeed undergoes translation along X_w".
* The swimmer: magswim.presets.paper_swimmer (c2/c1 = 2, xi_t/xi_n = 1/2, Mn_1 = 0.1, 3 mT, 1 Hz),
  whose steady orbit under (1, sin wt) the presets module states matches the red loop.

Symmetry arguments used below (derived in test_geometry_connection):
* mirror y -> -y: curl J(-theta) = diag(1, -1) curl J(theta). The red loop is invariant under
  theta -> -theta (with s -> s + pi, same orientation), so its y displacement is exactly 0.
* for equal links, mirror x -> -x composed with relabelling the links maps the black ellipse
  onto itself with reversed orientation, so D = -diag(-1, 1) D: again D_y = 0 exactly.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from magswim.geometry import Loop, black_loop, line_integral, stokes_integral, synthesize_loop
from magswim.model.kinematics import mobility_dense


@pytest.fixture(scope="module")
def reports():
    return {name: synthesize_loop(name) for name in ("red", "black")}


@pytest.mark.parametrize("name", ["red", "black"])
def test_translation_along_Xw(reports, name):
    """[G]: both loops translate along X_w: |y| < 1e-6 |x| per cycle, Stokes and simulation."""
    r = reports[name]
    L1 = r.swimmer.lengths[0]
    for d in (r.stokes_per_cycle, r.simulated_per_cycle):
        assert abs(d[0]) > 0.05 * L1
        assert abs(d[1]) < 1e-6 * abs(d[0])
    assert r.y_over_x["stokes"] < 1e-12  # exact by symmetry (module docstring)


@pytest.mark.parametrize("name", ["red", "black"])
def test_stokes_predicts_simulation(reports, name):
    """[G] eq. 10: the simulated displacement under u = H^-1 theta_d_dot equals the Stokes
    prediction. The red loop crosses the singular line (poles in u): it is integrated directly,
    stopping exactly at the crossings; the black loop avoids it (Fourier field, Dopri5)."""
    r = reports[name]
    assert r.displacement.stokes_vs_line < 1e-9
    assert r.displacement.simulated_vs_stokes < 1e-6
    assert r.displacement.simulation.tracking_error < 1e-6
    assert r.displacement.simulation.method == ("direct" if name == "red" else "fourier")


def test_red_control_singularities(reports):
    """[G] sec. IV-A: the inverted control of the red loop is discontinuous exactly when
    theta_1 = theta_2 (twice per cycle); the black loop's is smooth."""
    red, black = reports["red"].synthesis, reports["black"].synthesis
    assert len(red.crossings) == 2 and all(c.kind == "straight" for c in red.crossings)
    assert black.crossings == []
    assert np.max(np.abs(red.u_raw)) > 10 * 3e-3  # the sampled spikes dwarf B0
    assert black.raw_spectrum_tail > 0.05  # a genuinely non-classic input


def test_red_filtered_control_is_classic(reports):
    """[G] eq. 13: low-pass filtering (k <= 1), interpolating and normalising the red loop's
    control gives B = (1, sin wt). With per-component normalisation this is exact by symmetry
    (u(t + T/2) = diag(1, -1) u(t): Bx has even, By odd harmonics). Before normalisation the
    filtered field is B0' (1, r sin(wt + phi)) with B0' within 10 % of 3 mT, r ~ 0.94 and
    phi ~ -0.07 rad (the red loop is a one-harmonic fit of the classic orbit)."""
    s = reports["red"].synthesis
    assert s.classic.distance < 1e-6
    c = s.coefficients_filtered
    assert abs(c[1, 0, 0]) + abs(c[1, 1, 0]) < 1e-12 * abs(c[0, 0, 0])  # no first harmonic in Bx
    assert abs(c[0, 0, 1]) < 1e-12 * abs(c[0, 0, 0])  # no mean in By
    ratio = math.hypot(c[1, 0, 1], c[1, 1, 1]) / c[0, 0, 0]
    assert 0.85 < ratio < 1.05
    assert c[0, 0, 0] == pytest.approx(3e-3, rel=0.10)
    assert abs(s.classic.phase) < 0.15


def test_classic_input_reproduces_red_loop(reports):
    """The steady motion under B0 (1, sin wt) stays within 0.05 rad of the red loop and swims
    within 3 % of the red loop's Stokes displacement (the loop is an approximation of the orbit);
    the treated (filtered + normalised) input does the same."""
    r = reports["red"]
    target = r.stokes_per_cycle[0]
    for run in (r.classic, r.treated):
        assert run.orbit_error < 0.05
        assert run.displacement_per_cycle[0] == pytest.approx(target, rel=0.03)
        assert run.y_over_x < 1e-6


def _dense_line_integral(points, swimmer):
    """oint J dtheta [m] by the trapezoid rule on a periodic sampling ``points (M, 2)`` [rad]
    (spectrally accurate for a smooth loop), with ``J = P H^-1`` from the dense reference solve
    of the force balance (:func:`magswim.model.kinematics.mobility_dense`, an implementation
    independent of the O(N) sweep and of the curl J quadrature) and the tangent from the
    samples' FFT."""
    m = len(points)
    k = np.fft.fftfreq(m, d=1.0 / m)
    dth = np.fft.ifft(1j * k[:, None] * np.fft.fft(points, axis=0), axis=0).real
    G, _ = mobility_dense(points, swimmer)
    J = np.einsum("mij,mjk->mik", G[:, :2], np.linalg.inv(G[:, 2:]))
    return np.einsum("mij,mj->i", J, dth) * (2 * math.pi / m)


def _red_samples(m):
    """[G] eq. 9 sampled at s = (k + 0.3) 2 pi / m (off the samples where theta1 = theta2)."""
    s = (np.arange(m) + 0.3) * 2 * math.pi / m
    return np.stack([0.35 * np.sin(s - 1.817), 0.53 * np.sin(s - 0.7186)], -1)


def test_black_loop_direction_and_magnitude(reports):
    """The black loop moves along -X_w (the paper says 'along X_w' without a sign), the red one
    along +X_w; both Stokes integrals against the dense line integral, whose error is estimated
    by halving its samples (spectral convergence: the finer one is far better than that)."""
    for name, samples in (("black", lambda m: black_loop().samples(m)), ("red", _red_samples)):
        r = reports[name]
        fine, coarse = (_dense_line_integral(samples(m), r.swimmer)[0] for m in (4096, 2048))
        err = abs(fine - coarse)
        assert err < 1e-12 * abs(fine)
        assert r.stokes_per_cycle[0] == pytest.approx(fine, abs=10 * err + 1e-11 * abs(fine))
    assert reports["black"].stokes_per_cycle[0] < 0 < reports["red"].stokes_per_cycle[0]


def test_symmetry_explains_zero_y(sw):
    """Any loop invariant under theta -> -theta has D_y = 0 (mirror symmetry); a generic loop
    does not, so the paper's loops are special."""
    sym = Loop.sinusoids((0.6, 0.2), (0.4, -1.3))  # theta(s + pi) = -theta(s)
    d = stokes_integral(sym, sw)
    assert abs(d[1]) < 1e-14 * abs(d[0])
    generic = Loop.ellipse((0.4, -0.3), (0.3, 0.2), 0.2)
    g = line_integral(generic, sw)
    assert abs(g[1]) > 1e-3 * abs(g[0])


def test_reports_serialise(reports):
    for r in reports.values():
        s = json.dumps(r.to_dict())
        assert "stokes_per_cycle_m" in s and "crossings" in s


def test_synthesize_loop_from_file_dimensionless(tmp_path):
    """The CLI path: a loop file and a dimensionless swimmer (L1 = 1, omega = 1); the field
    amplitude defaults to the one giving Mn_1 = 0.1."""
    from magswim.model import Swimmer

    p = tmp_path / "loop.csv"
    np.savetxt(p, black_loop().samples(48), delimiter=",")
    sw = Swimmer.from_groups([0.1, 0.2])
    r = synthesize_loop(str(p), swimmer=sw, omega=1.0, periods=2)
    assert r.b0 == pytest.approx(1.0)  # Mn_1 = 0.1 = m_t,1 B0 with from_groups' scales
    assert r.displacement.max_difference < 1e-6
    # J = P H^-1 depends on the geometry only: the dense line integral on this swimmer
    ref = _dense_line_integral(black_loop().samples(4096), sw)[0]
    assert r.stokes_per_cycle[0] == pytest.approx(ref, rel=1e-9)
    json.dumps(r.to_dict())


def test_steady_runs_only_where_needed(reports):
    """'auto': the treated/classic runs accompany the red loop (it crosses the singular line),
    not the smooth black loop, whose raw control is the input itself."""
    assert reports["red"].treated is not None and reports["red"].classic is not None
    assert reports["black"].treated is None and reports["black"].classic is None
    with pytest.raises(ValueError, match="steady_runs"):
        synthesize_loop("black", steady_runs="sometimes")
