"""Tests for magswim.lab.coils: geometry (magpylib), calibration, drive conversion, limits."""

from __future__ import annotations

import re

import numpy as np
import pytest

from magswim.lab.coils import (
    MU_0,
    CoilCalibration,
    CoilSystem,
    HelmholtzPair,
    fit_calibration,
    helmholtz_center_field,
    uniform_radius,
    uniformity_map,
)


def _pair(axis: str = "x", **kw: object) -> HelmholtzPair:
    base: dict[str, object] = dict(
        radius=0.06, turns=120, wire_resistance=2.4, inductance=6e-3, axis=axis
    )
    base.update(kw)
    return HelmholtzPair(**base)  # type: ignore[arg-type]


@pytest.fixture
def system() -> CoilSystem:
    x = _pair("x")
    y = _pair("y", radius=0.08, turns=150, wire_resistance=3.1, inductance=9e-3)
    cal = CoilCalibration(tesla_per_amp=(1.80e-3, 1.69e-3), offset=(2e-5, -1e-5))
    return CoilSystem(x, y, supply_voltage=12.0, max_current=4.0, calibration=cal)


# -- geometry ---------------------------------------------------------------------------------
def _biot_savart_center(radius: float, turns: int, spacing: float, n: int = 64) -> float:
    """Axial field per ampere at the centre of two coaxial circular loops at z = +-spacing/2,
    summed element by element from the Biot-Savart law dB = mu0 I dl x r / (4 pi |r|^3)
    (midpoint rule on the exact circle; at an on-axis point every element contributes the
    same, so the sum is exact to round-off for any n)."""
    phi = (np.arange(n) + 0.5) * 2 * np.pi / n
    total = np.zeros(3)
    for zc in (-spacing / 2, spacing / 2):
        pos = np.stack([radius * np.cos(phi), radius * np.sin(phi), np.full(n, zc)], -1)
        dl = np.stack([-np.sin(phi), np.cos(phi), np.zeros(n)], -1) * radius * 2 * np.pi / n
        r = -pos  # from each element to the centre
        total += turns * MU_0 / (4 * np.pi) * np.sum(
            np.cross(dl, r) / np.linalg.norm(r, axis=1, keepdims=True) ** 3, axis=0)
    assert abs(total[0]) < 1e-12 * abs(total[2]) and abs(total[1]) < 1e-12 * abs(total[2])
    return float(total[2])


@pytest.mark.parametrize(("radius", "turns"), [(0.02, 1), (0.06, 120), (0.15, 400)])
def test_magpylib_matches_closed_form(radius: float, turns: int) -> None:
    pair = _pair("x", radius=radius, turns=turns)
    reference = _biot_savart_center(radius, turns, spacing=radius)  # Helmholtz: d = R
    # the closed form (4/5)^(3/2) mu0 N / R against the element sum: round-off only
    assert helmholtz_center_field(radius, turns) == pytest.approx(reference, rel=1e-12)
    assert pair.closed_form_center_field_per_amp() == pytest.approx(reference, rel=1e-12)
    # magpylib's current-loop model (elliptic integrals) against the same sum: measured 1e-15
    assert abs(pair.center_field_per_amp / reference - 1) < 1e-12


def test_non_helmholtz_spacing_closed_form() -> None:
    pair = _pair("y", spacing=0.09)
    reference = _biot_savart_center(pair.radius, pair.turns, spacing=0.09)
    # magpylib and the closed form against the element sum: measured 1e-15
    assert abs(pair.center_field_per_amp / reference - 1) < 1e-12
    assert abs(pair.closed_form_center_field_per_amp() / reference - 1) < 1e-12


@pytest.mark.parametrize("axis", ["x", "y"])
def test_field_points_along_axis(axis: str) -> None:
    b = _pair(axis).field_per_amp()
    k = "xy".index(axis)
    assert b[k] > 0
    assert np.all(np.abs(np.delete(b, k)) < 1e-12 * b[k])
    pts = np.zeros((4, 5, 3))
    assert _pair(axis).field_per_amp(pts).shape == (4, 5, 3)


@pytest.mark.parametrize(
    ("kw", "pattern"),
    [
        (dict(radius=-0.1), r"radius = -0\.1 .*\(0, inf\) m"),
        (dict(turns=0), r"turns = 0 .*integers >= 1"),
        (dict(turns=2.5), r"turns = 2\.5 .*integers >= 1"),
        (dict(spacing=0.0), r"spacing = 0\.0 .*\(0, inf\) m"),
        (dict(wire_resistance=float("nan")), r"wire_resistance = nan .*ohm"),
        (dict(inductance=-1e-3), r"inductance = -0\.001 .*\[0, inf\) H"),
        (dict(axis="z"), r"axis = 'z' .*\{'x', 'y'\}"),
    ],
)
def test_pair_validation_names_parameter_value_and_range(kw: dict, pattern: str) -> None:
    base = dict(radius=0.06, turns=120, wire_resistance=2.4, inductance=6e-3, axis="x")
    with pytest.raises(ValueError, match=pattern):
        HelmholtzPair(**{**base, **kw})


def test_spacing_defaults_to_radius() -> None:
    assert _pair("x", radius=0.07).spacing == 0.07


def test_coil_system_validation() -> None:
    x, y = _pair("x"), _pair("y")
    with pytest.raises(ValueError, match="axis='y'"):
        CoilSystem(x, x, 12.0, 4.0)
    with pytest.raises(ValueError, match=r"supply_voltage = 0 .*\(0, inf\) V"):
        CoilSystem(x, y, 0, 4.0)
    with pytest.raises(ValueError, match=r"max_current = -1"):
        CoilSystem(x, y, 12.0, -1)
    nominal = CoilSystem(x, y, 12.0, 4.0).calibration
    assert nominal is not None
    assert nominal.tesla_per_amp[0] == pytest.approx(x.center_field_per_amp)


# -- uniformity -------------------------------------------------------------------------------
@pytest.mark.parametrize("plane", ["xy", "mid"])
def test_uniformity_grows_away_from_centre(plane: str) -> None:
    pair = _pair("x")
    n = 41
    umap = uniformity_map(pair, extent=0.5 * pair.radius, n=n, plane=plane)  # type: ignore[arg-type]
    dev = umap.deviation
    c = n // 2
    assert dev.shape == (n, n)
    assert dev[c, c] < 1e-12
    # deviation increases monotonically from the centre along both grid axes
    for ray in (dev[c, c:], dev[c, c::-1], dev[c:, c], dev[c::-1, c]):
        assert np.all(np.diff(ray[1:]) > 0)
    r1 = uniform_radius(pair, 0.01, plane=plane)  # type: ignore[arg-type]
    assert 0.15 * pair.radius < r1 < 0.5 * pair.radius
    assert uniform_radius(pair, 0.001, plane=plane) < r1  # type: ignore[arg-type]
    # grid estimate agrees with the ray search to within a grid step
    step = umap.x[1] - umap.x[0]
    assert abs(umap.radius_below(0.01) - r1) <= 1.5 * step


# -- calibration ------------------------------------------------------------------------------
def _synthetic_pairs(rng: np.random.Generator, m: int, k: np.ndarray, off: np.ndarray, sd: float):
    currents = rng.uniform(-3.0, 3.0, size=(m, 2))
    fields = currents * k + off + rng.normal(0.0, sd, size=(m, 2))
    return currents, fields


def test_fit_calibration_recovers_constants_within_stated_uncertainty() -> None:
    rng = np.random.default_rng(12)
    k_true = np.array([1.8e-3, -1.7e-3])  # y pair wired reversed
    off_true = np.array([3e-5, -2e-5])
    sd = 2e-5
    cur, fld = _synthetic_pairs(rng, 40, k_true, off_true, sd)
    cal = fit_calibration(cur, fld)
    assert cal.tesla_per_amp_std is not None and cal.offset_std is not None
    assert cal.residual_std is not None
    for a in range(2):
        assert abs(cal.tesla_per_amp[a] - k_true[a]) < 3 * cal.tesla_per_amp_std[a]
        assert abs(cal.offset[a] - off_true[a]) < 3 * cal.offset_std[a]
        assert cal.residual_std[a] == pytest.approx(sd, rel=0.3)
    np.testing.assert_allclose(cal.currents_for_field(cal.field_from_currents(cur)), cur)


def test_fit_calibration_uncertainty_is_calibrated() -> None:
    """Over many noisy data sets the stated sigma matches the actual scatter."""
    rng = np.random.default_rng(5)
    k_true, off_true, sd = np.array([1.8e-3, 1.7e-3]), np.zeros(2), 5e-5
    est, stated = [], []
    for _ in range(300):
        cal = fit_calibration(*_synthetic_pairs(rng, 25, k_true, off_true, sd))
        est.append(cal.tesla_per_amp)
        stated.append(cal.tesla_per_amp_std)
    scatter = np.std(np.array(est), axis=0, ddof=1)
    ratio = scatter / np.mean(np.array(stated), axis=0)
    assert np.all((ratio > 0.8) & (ratio < 1.2))


def test_fit_calibration_axes_measured_separately_and_errors() -> None:
    rng = np.random.default_rng(1)
    cur = np.full((20, 2), np.nan)
    fld = np.full((20, 2), np.nan)
    cur[:10, 0] = np.linspace(-2, 2, 10)
    fld[:10, 0] = 1.5e-3 * cur[:10, 0] + rng.normal(0, 1e-6, 10)
    cur[10:, 1] = np.linspace(-2, 2, 10)
    fld[10:, 1] = 1.2e-3 * cur[10:, 1] + rng.normal(0, 1e-6, 10)
    cal = fit_calibration(cur, fld, fit_offset=False)
    np.testing.assert_allclose(cal.tesla_per_amp, [1.5e-3, 1.2e-3], rtol=1e-3)
    assert cal.offset == (0.0, 0.0)
    with pytest.raises(ValueError, match="shape"):
        fit_calibration(np.zeros((5, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="do not vary"):
        fit_calibration(np.ones((5, 2)), np.ones((5, 2)))
    with pytest.raises(ValueError, match="axis x: 2 valid"):
        fit_calibration(np.ones((2, 2)), np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"tesla_per_amp\[y\] = 0\.0"):
        CoilCalibration(tesla_per_amp=(1e-3, 0.0))


# -- drive conversion -------------------------------------------------------------------------
def test_static_and_dynamic_duty(system: CoilSystem) -> None:
    b = np.array([1e-3, -2e-3])
    i = system.currents_for_field(b)
    np.testing.assert_allclose(system.field_for_currents(i), b)
    r = np.array([system.x.wire_resistance, system.y.wire_resistance])
    lind = np.array([system.x.inductance, system.y.inductance])
    np.testing.assert_allclose(system.duty_for_field(b), r * i / 12.0)
    # ramp: duty = (R I + L dI/dt) / V exactly for a linear current
    t = np.linspace(0.0, 0.1, 101)
    cur = np.column_stack([10.0 * t, -5.0 * t])
    duty = system.duty_for_currents(cur, t)
    np.testing.assert_allclose(duty, (r * cur + lind * np.array([10.0, -5.0])) / 12.0)


def test_current_response_exact_step(system: CoilSystem) -> None:
    t = np.linspace(0.0, 0.02, 41)
    duty = np.tile([0.5, -0.25], (t.size, 1))
    i = system.current_response(t, duty)
    r = np.array([system.x.wire_resistance, system.y.wire_resistance])
    tau = np.array([system.x.time_constant, system.y.time_constant])
    expect = (duty * 12.0 / r) * (1.0 - np.exp(-t[:, None] / tau))
    np.testing.assert_allclose(i, expect, rtol=1e-12, atol=1e-15)


def test_zoh_duty_inverts_current_response(system: CoilSystem) -> None:
    t = np.sort(np.random.default_rng(0).uniform(0, 0.5, 200))
    b = np.column_stack([2e-3 * np.sin(2 * np.pi * 3 * t), 2e-3 * np.cos(2 * np.pi * 3 * t)])
    i = system.currents_for_field(b)
    duty = system.duty_for_currents(i, t, method="zoh")
    np.testing.assert_allclose(system.current_response(t, duty, i0=i[0]), i, atol=1e-12)
    np.testing.assert_allclose(system.field_response(t, duty, i0=i[0]), b, atol=1e-14)
    # the gradient formula agrees to discretisation accuracy for a smooth waveform
    t2 = np.linspace(0, 0.5, 5001)
    b2 = np.column_stack([2e-3 * np.sin(2 * np.pi * 3 * t2), 2e-3 * np.cos(2 * np.pi * 3 * t2)])
    i2 = system.currents_for_field(b2)
    got = system.current_response(t2, system.duty_for_currents(i2, t2), i0=i2[0])
    assert np.max(np.abs(got - i2)) < 1e-3 * np.max(np.abs(i2))


def test_zero_inductance_follows_instantly() -> None:
    x = _pair("x", inductance=0.0)
    y = _pair("y", inductance=0.0)
    s = CoilSystem(x, y, 12.0, 4.0)
    t = np.linspace(0, 1, 5)
    duty = np.column_stack([np.linspace(0, 0.5, 5), np.zeros(5)])
    np.testing.assert_allclose(s.current_response(t, duty), duty * 12.0 / 2.4)
    i = s.current_response(t, duty)
    np.testing.assert_allclose(s.duty_for_currents(i, t, method="zoh"), duty)


# -- limits -----------------------------------------------------------------------------------
def test_check_waveform_accepts_feasible(system: CoilSystem) -> None:
    t = np.linspace(0, 1, 1001)
    b = 3e-3 * np.column_stack([np.cos(2 * np.pi * 5 * t), np.sin(2 * np.pi * 5 * t)])
    w = system.check_waveform(t, b)
    assert w.duty.shape == (1001, 2)
    assert np.max(np.abs(w.duty)) <= 1.0
    np.testing.assert_allclose(w.duty, system.duty_for_field(b, t))


def test_check_waveform_refuses_too_fast_step(system: CoilSystem) -> None:
    t = np.arange(21) * 1e-4  # 10 kHz samples
    b = np.zeros((21, 2))
    b[10:, 1] = 2e-3  # 2 mT step on y within one sample
    # independent computation of the first offending sample
    i = (b - np.array([2e-5, -1e-5])) / np.array([1.80e-3, 1.69e-3])
    duty = (3.1 * i[:, 1] + 9e-3 * np.gradient(i[:, 1], t)) / 12.0
    k = int(np.flatnonzero(np.abs(duty) > 1)[0])
    with pytest.raises(ValueError) as exc:
        system.check_waveform(t, b)
    msg = str(exc.value)
    assert "voltage/duty limit" in msg
    assert f"t = {t[k]:.6g} s" in msg
    assert f"duty = {duty[k]:.6g}" in msg
    assert "axis y" in msg
    # the same step spread over 50 ms is fine
    t_slow = np.linspace(0, 0.1, 201)
    b_slow = np.column_stack([np.zeros(201), np.clip((t_slow - 0.02) / 0.05, 0, 1) * 2e-3])
    system.check_waveform(t_slow, b_slow)


def test_check_waveform_current_and_slew_limits(system: CoilSystem) -> None:
    t = np.linspace(0, 1, 101)
    b = np.column_stack([np.linspace(0, 9e-3, 101), np.zeros(101)])  # reaches 5 A
    i_x = (b[:, 0] - 2e-5) / 1.80e-3
    k = int(np.flatnonzero(np.abs(i_x) > 4.0)[0])
    with pytest.raises(ValueError, match=re.escape(f"t = {t[k]:.6g} s")) as exc:
        system.check_waveform(t, b)
    assert "current limit" in str(exc.value) and f"I = {i_x[k]:.6g} A" in str(exc.value)

    slow = CoilSystem(system.x, system.y, 12.0, 4.0, system.calibration, max_slew=1.0)
    t2 = np.linspace(0, 1, 11)
    b2 = np.column_stack([np.zeros(11), np.linspace(0, 3.38e-3, 11)])  # ~2 A/s
    with pytest.raises(ValueError, match=r"slew limit exceeded at t = 0 s on axis y"):
        slow.check_waveform(t2, b2)
    with pytest.raises(ValueError, match="strictly increasing"):
        system.check_waveform(np.array([0.0, 0.1, 0.1]), np.zeros((3, 2)))
