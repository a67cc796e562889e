"""Each primitive moves the simulated swimmer as planned (paper, sections IV-D and V).

Every plan is checked on the planner's own model (the prediction is a fresh simulation of the
swimmer under the exported FieldProgram); tolerances are stated in each test. The naive plan
(legs flown for length / speed along their geometric direction) is the comparison that shows the
measured transients matter.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from magswim.fields import classic
from magswim.planning import (
    plan_arc,
    plan_polyline,
    plan_rectangle,
    plan_translation,
    plan_turn,
    rectangle_points,
    rotate_state,
)
from magswim.planning._geometry import rot, wrap_angle
from magswim.simulate import Dop853, simulate


def _along_cross(d, direction):
    e = np.array([math.cos(direction), math.sin(direction)])
    return float(d @ e), float(-d[0] * e[1] + d[1] * e[0])


@pytest.mark.parametrize("direction", [0.0, 1.0, -2.5])
def test_translation_distance(character, direction):
    """Translate 5 mm from rest: the centroid moves 5 mm +- 2 % (brief) along the direction;
    measured -0.22 % (the in-stroke wiggle at the end, 0.06 mm), so also assert 0.5 %, and
    sideways < 30 um."""
    p = plan_translation(5e-3, direction, character=character)
    c = p.centroid()
    along, cross = _along_cross(c[-1] - c[0], direction)
    assert along == pytest.approx(5e-3, rel=0.02)
    assert along == pytest.approx(5e-3, rel=0.005)
    assert abs(cross) < 30e-6
    assert p.metrics.arrival_error < 0.1e-3


def test_translation_field_is_the_papers_input(character):
    """The translation schedule is R_phi B0 (1, sin wt) on [0, t_end) and zero after it."""
    p = plan_translation(3e-3, 0.4, character=character)
    phi = p.schedule.angles[0]
    t = np.linspace(0.0, p.schedule.t_end * 0.999, 57)
    np.testing.assert_allclose(p.field(t), classic(character.b0, character.omega)
                               .rotated(phi)(t), atol=1e-18)
    np.testing.assert_array_equal(p.field(np.array([p.schedule.t_end + 0.1])), [[0.0, 0.0]])
    assert abs(wrap_angle(phi - 0.4)) < math.radians(2)  # small cross-track correction


@pytest.mark.parametrize("angle", [math.pi / 2, -math.pi / 2, math.pi])
def test_turn_in_place(character, angle):
    """u_rot = R_{w_slow t} u_trans with w_slow = w/10 (paper V-D). After the turn and a 3-period
    hold the direction of motion is heading + angle within 1 deg, and while the field rotates
    the centroid stays within the measured circle's diameter 2 R(w_slow) (~2.1 mm, a fifth of
    the 10 mm body) plus 0.15 mm for the entry transient and wiggle."""
    p = plan_turn(angle, character=character)
    w = character.omega / 10
    t = np.linspace(0, abs(angle) / w * 0.999, 31)
    expect = classic(character.b0, character.omega).rotating(math.copysign(w, angle))(t)
    np.testing.assert_allclose(p.field(t), expect, atol=1e-17)
    assert abs(p.metrics.extra["heading_error_rad"]) < math.radians(1.0)
    R = character.radius_for_rate(math.copysign(w, angle))
    assert p.metrics.max_cross_track < 2 * R + 0.15e-3


def test_full_turn_returns_near_the_start(character):
    """A full 2 pi turn describes the whole circle: the centroid ends within 0.4 mm of where it
    started (measured 0.33 mm: the entry transient from rest shifts the circle)."""
    p = plan_turn(2 * math.pi, character=character, hold_periods=0)
    assert p.metrics.arrival_error < 0.4e-3


@pytest.mark.parametrize("radius,tol", [(3e-3, 0.02), (1e-3, 0.03)])
def test_arc_radius(character, radius, tol):
    """A full circle flown with the calibrated rotation rate has the requested radius: circle
    fitted to the centroid after the start transient within 2 % (3 mm) / 3 % (1 mm);
    the rate is close to the nominal speed / radius (within 20 %: the swimmer speeds up on
    tight circles, measured)."""
    p = plan_arc(radius, 2 * math.pi, character=character)
    ex = p.metrics.extra
    assert ex["radius_fit_m"] == pytest.approx(radius, rel=tol)
    assert ex["rate_rad_s"] == pytest.approx(ex["nominal_rate_rad_s"], rel=0.2)
    assert p.metrics.max_cross_track < 0.25e-3


@pytest.mark.parametrize("sweep", [math.pi / 2, -math.pi])
def test_arc_end_point(character, sweep):
    """A 3 mm arc ends within 0.15 mm of the reference end point and never strays more than
    0.2 mm from the arc (measured 0.08 / 0.13 mm)."""
    p = plan_arc(3e-3, sweep, character=character, heading=0.3, start=(1e-3, -2e-3))
    assert p.metrics.arrival_error < 0.15e-3
    assert p.metrics.max_cross_track < 0.2e-3


def test_rectangle_corners(character, rectangle):
    """Paper eq. 14 on a 5 mm square: at each switching instant t_1..t_3 the centroid is within
    0.3 mm of its corner and it arrives within 0.3 mm of the start (measured <= 0.06 mm: the
    in-stroke wiggle). The field turns by ~pi/2 at each switch (plus the cross-track correction
    of the measured transient, < 10 deg)."""
    m = rectangle.metrics
    assert len(m.switch_errors) == 3
    assert max(m.switch_errors) < 0.3e-3
    assert m.arrival_error < 0.3e-3
    assert max(m.corner_errors) < 0.3e-3
    turns = np.degrees(wrap_angle(np.diff(rectangle.schedule.angles)))
    np.testing.assert_allclose(turns, 90.0, atol=10.0)
    # eq. 14: on each leg the field is R_{angle_k} u_trans(t) in global time
    u = classic(character.b0, character.omega)
    for k, (a, b) in enumerate(zip(rectangle.schedule.times[:-1], rectangle.schedule.times[1:],
                                   strict=True)):
        t = np.linspace(a, b, 13)[1:-1]
        np.testing.assert_allclose(rectangle.field(t),
                                   u.rotated(rectangle.schedule.angles[k])(t), atol=1e-18)


def test_naive_rectangle_misses_the_corners(character):
    """Without the measured transients (legs of length / speed along the sides) the same
    square misses its corners by more than the 0.3 mm tolerance (measured 0.66 mm): the
    corner test above can fail. The paper's eq. 14 taken literally (field exactly
    R_{k pi/2} u_trans, switching times from the measured speed and along-track transient)
    still misses by 0.67 mm: a 90 deg switch also shifts the swimmer ~0.4 mm sideways, which
    only the steering correction (default) cancels."""
    p = plan_rectangle(5e-3, character=character, compensate=False)
    assert p.metrics.max_corner_error > 0.3e-3
    lit = plan_rectangle(5e-3, character=character, steer=False)
    np.testing.assert_allclose(wrap_angle(lit.schedule.angles - np.arange(4) * math.pi / 2
                                          + character.heading_offset), 0.0, atol=1e-12)
    assert lit.metrics.max_corner_error > 0.3e-3
    assert lit.metrics.switch_errors[0] < 0.1e-3  # the first leg's timing is right


def test_table_and_exact_transients_agree(character, rectangle):
    """Switching times from the characterisation table and from exact measurement at the
    predicted state agree within 0.05 s (of 36 s) and give the same corner accuracy."""
    ex = plan_rectangle(5e-3, character=character, transients="exact")
    np.testing.assert_allclose(ex.switch_times, rectangle.switch_times, atol=0.05)
    assert ex.metrics.max_corner_error < 0.3e-3


def test_rotated_plan_gives_rotated_trajectory(character):
    """Rotation equivariance (the model and the field are isotropic): planning the rotated
    polygon from the rotated state gives the same switching times and field angles turned by
    the rotation (to 1e-9 of the duration, 1e-9 rad), and the rotated trajectory to what the
    plans' own small differences and the integration allow (below 1e-9 of the path size)."""
    a = 0.7
    W = rectangle_points(5e-3, 3e-3)
    p1 = plan_polyline(W, character=character)
    p2 = plan_polyline(W @ rot(a).T, character=character, q0=rotate_state(p1.q0, a))
    np.testing.assert_allclose(p2.switch_times, p1.switch_times, atol=1e-9 * p1.total_time)
    np.testing.assert_allclose(wrap_angle(p2.schedule.angles - p1.schedule.angles - a), 0.0,
                               atol=1e-9)
    ts = np.linspace(*p1.t_span, 400)

    def centroid(plan, method):
        return simulate(character.swimmer, plan.field, plan.t_span, plan.q0, method=method,
                        save_at=ts).centroid()

    c1, c2 = (centroid(p, character.method) for p in (p1, p2))
    # Bound. The plans differ by their own numerical solves (a leg's angle is a fixed-point
    # iteration stopped at 1e-11 rad, on transients simulated at rtol 1e-10): dphi_k per leg,
    # dt_k per switch. To first order a leg turned by dphi_k moves what follows by
    # dphi_k (l_k + 2 D_a + wiggle) (its length, the turns into and out of it, the rotated
    # wiggle) and a switch dt_k late by dt_k (2 v + D_t,k): the leg before it flies longer,
    # the one after it shorter, and the transient of its turn is taken at another phase.
    # D_a, D_t,k: the transient table's rates of change with the turn and with the switching
    # time at the plan's turns (the first leg's turn, from rest, taken alike). Each simulation
    # adds its own error: its change from a run at rtol 1e-12. (Measured: 1.1e-12 m against a
    # bound of 3.9e-12 m.)
    dphi = np.abs(wrap_angle(p2.schedule.angles - p1.schedule.angles - a))
    dt = np.abs(p2.switch_times - p1.switch_times)
    legs = np.array([s.length for s in p1.reference.segments])
    at = list(zip(wrap_angle(np.diff(p1.schedule.angles)),
                  [character.phase(t) for t in p1.switch_times], strict=True))
    e = 1e-4

    def rate(b, p, db, dp):  # the table is bilinear: the larger one-sided difference
        d0 = character.transient(b, p)
        return max(np.abs(character.transient(b + s * db, p + s * dp) - d0).max()
                   for s in (1.0, -1.0)) / e

    d_a = max(rate(b, p, e, 0.0) for b, p in at)
    d_t = np.array([rate(b, p, 0.0, e) for b, p in at]) / character.period
    tight = Dop853(rtol=1e-12, atol=1e-14)
    e_sim = sum(np.abs(centroid(p, tight) - c).max() for p, c in ((p1, c1), (p2, c2)))
    bound = (dphi @ (legs + 2 * d_a + character.wiggle_amplitude)
             + dt @ (2 * character.speed + d_t) + e_sim)
    assert np.abs(c1 @ rot(a).T - c2).max() <= bound


def test_prediction_is_a_fresh_simulation_of_the_field(character, rectangle):
    """The plan's trajectory is the core simulation of its FieldProgram (no bookkeeping
    shortcuts): re-simulating with the scipy integrator agrees to 1 um."""
    from magswim.simulate import Scipy

    tr = simulate(character.swimmer, rectangle.field, rectangle.t_span, rectangle.q0,
                  method=Scipy(rtol=1e-10, atol=1e-12), save_at=rectangle.trajectory.t[::50])
    assert np.abs(tr.centroid() - rectangle.centroid()[::50]).max() < 1e-6


@pytest.mark.parametrize("kw", [dict(t0=0.37), dict(ccw=False), dict(height=3e-3, heading=1.0),
                                dict(t0=0.81, ccw=False, transients="exact")])
def test_rectangle_variants(character, kw):
    """Other phases of the first switch (the transient depends on it), clockwise turns, a
    5 x 3 mm rectangle at 57 deg: corners within 0.3 mm (measured <= 0.06 mm)."""
    p = plan_rectangle(5e-3, character=character, **kw)
    assert p.metrics.max_corner_error < 0.3e-3


def test_sharp_zigzag(character):
    """Turns of 140 and 147 deg lie beyond the table (120 deg), where the swimmer turns one
    way or the other depending on the phase; they are measured exactly at their phase and
    the corners are still hit within 0.3 mm (measured 0.05 mm)."""
    W = np.array([[0, 0], [4e-3, 0], [1e-3, 3e-3], [5e-3, 3e-3]])
    p = plan_polyline(W, character=character)
    assert np.all(np.abs(np.degrees(wrap_angle(np.diff(p.schedule.angles)))) > 130)
    assert p.metrics.max_corner_error < 0.3e-3
