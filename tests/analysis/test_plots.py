"""Smoke tests of ``magswim.plotting.analysis`` on small real results (Agg backend)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from magswim.analysis import basins, phase_portrait, scan_magnetoviscous  # noqa: E402
from magswim.design import frequency_response, selectivity, sweep_magnetizations  # noqa: E402
from magswim.fields import classic  # noqa: E402
from magswim.plotting import analysis as P  # noqa: E402
from magswim.presets import PAPER, paper_swimmer  # noqa: E402

FIELD = classic(PAPER.b0, PAPER.omega)


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def test_limit_cycle_and_basin_figures(tmp_path):
    sw = paper_swimmer()
    fig = P.plot_limit_cycles(phase_portrait(sw, FIELD, periods=3, points_per_period=20),
                              paper_loop=PAPER.red_loop)
    assert len(fig.axes[0].lines) >= 12 + 1
    fig.savefig(tmp_path / "lc.png")
    fig = P.plot_basins(basins(sw, FIELD, n=5, periods=20))
    assert fig.axes[0].images
    fig.savefig(tmp_path / "basins.png")


def _line(ax, label):
    (ln,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return ln


def test_stability_scan_plots_data_and_clips_round_off(tmp_path):
    """|mu| drawn where resolved; mu_2 below the eigenvalues' resolution drawn from Liouville's
    formula (white diamonds); multipliers only known to be below the resolution drawn at the
    resolution (downward triangles), never as data. Mn_1 = 0.05 (both resolved), 0.5 (mu_2 ~
    1e-30 from Liouville), 2 (both below the resolution)."""
    sc = scan_magnetoviscous(np.array([0.05, 0.5, 2.0]))
    fig = P.plot_stability_scan(sc, logx=True)
    ax = fig.axes[0]
    mu = np.abs(sc.multipliers)
    assert sc.resolved.tolist() == [[True, True], [True, True], [False, False]]
    assert sc.from_liouville.tolist() == [[False, False], [False, True], [False, False]]
    y1 = _line(ax, r"$|\mu_1|$").get_ydata()
    y2 = _line(ax, r"$|\mu_2|$").get_ydata()
    np.testing.assert_array_equal(y1[:2], mu[:2, 0])
    np.testing.assert_array_equal(y2[:2], mu[:2, 1])
    assert np.isnan(y1[2]) and np.isnan(y2[2])  # unresolved: not drawn as data
    liou = [ln for ln in ax.get_lines() if "Liouville" in ln.get_label()]
    assert len(liou) == 1 and liou[0].get_ydata().tolist() == [mu[1, 1]]
    clipped = [ln for ln in ax.get_lines() if "< resolution" in ln.get_label()]
    assert len(clipped) == 2
    for ln in clipped:
        assert ln.get_marker() == "v"
        np.testing.assert_array_equal(ln.get_ydata(), [sc.resolution[2]])
    assert ax.get_ylim()[0] <= min(mu[1, 1], sc.resolution.min())
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "below the integrator's resolution" in labels
    fig.savefig(tmp_path / "scan.png")


def test_branch_keeps_equal_links_visible():
    """Equal links share one angle along the branch: link 1 is drawn wide with open markers
    under link 2, so both stay visible."""
    from magswim.analysis import continue_orbit
    from magswim.fields import harmonic
    from magswim.model import Swimmer

    rot = harmonic(1.0, cos=(1.0, 0.0), sin=(0.0, 1.0))
    br = continue_orbit(lambda mn: (Swimmer.from_groups(magnetoviscous_t=[mn, mn]), rot), 0.6,
                        parameter="Mn", bounds=(0.4, 0.6), direction=-1, max_points=4)
    fig = P.plot_branch(br)
    l1 = _line(fig.axes[0], r"$\theta_1$")
    l2 = _line(fig.axes[0], r"$\theta_2$")
    np.testing.assert_allclose(l1.get_ydata(), l2.get_ydata(), equal_nan=True, atol=1e-9)
    assert l1.get_linewidth() > 2 * l2.get_linewidth() and l1.get_zorder() < l2.get_zorder()
    assert l1.get_markerfacecolor() == "none" and l1.get_marker() != l2.get_marker()


def test_scan_design_response_selectivity_figures(tmp_path):
    c = np.linspace(0.05, 0.6, 4)
    fig = P.plot_design_heatmap(sweep_magnetizations(c, c, periods=6))
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any("optimum" in s for s in labels) and any("paper" in s for s in labels)
    w = 2 * np.pi * np.array([0.5, 1.0, 2.0, 4.0])
    curve = frequency_response(paper_swimmer(), w, b0=PAPER.b0, transient_periods=40)
    fig = P.plot_response(curve)
    speed = _line(fig.axes[0], "mean speed")
    np.testing.assert_allclose(speed.get_xdata(), w / (2 * np.pi))  # in Hz
    np.testing.assert_allclose(speed.get_ydata(), curve.speed * 1e3)  # in mm/s
    assert fig.axes[0].get_xlabel() == "frequency [Hz]"
    fig = P.plot_selectivity(selectivity(paper_swimmer(magnetoviscous=0.1),
                                         paper_swimmer(magnetoviscous=0.4), w, [1e-3, 3e-3],
                                         transient_periods=40))
    fig.savefig(tmp_path / "sel.png")
