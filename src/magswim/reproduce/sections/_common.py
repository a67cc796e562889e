"""What the sections share: the paper's field in words, the paper's swimmer on its limit cycle
(computed once per context), our red-loop fit of Mn_1, and small numeric helpers."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ...fields.program import classic
from ...presets import PAPER, paper_swimmer
from ...simulate.api import Dop853, simulate

if TYPE_CHECKING:
    from ..context import Context


# the paper's notation for the field, with its numbers and units
def _field_text(b0: float = PAPER.b0, omega: float = PAPER.omega) -> str:
    w = "2\\pi" if math.isclose(omega, 2 * math.pi) else f"{omega:.4g}"
    return (rf"$B = B_0\,(1, \sin\omega t)$, $B_0$ = {b0 * 1e3:.3g} mT ({b0 * 1e4:.3g} G), "
            rf"$\omega$ = ${w}$ rad/s")


_FIELD_PLAIN = (f"B = B0 (1, sin wt), B0 = {PAPER.b0 * 1e3:.3g} mT ({PAPER.b0 * 1e4:.3g} G), "
                "w = 2 pi rad/s")


def _harmonics(t, theta, omega):
    """First-harmonic amplitude and phase: theta_i ~ a_i sin(w t + phi_i) (uniform samples over
    whole periods, last sample excluded)."""
    out = []
    for i in range(theta.shape[1]):
        c = 2j * np.mean(theta[:, i] * np.exp(-1j * omega * t))
        out.append((float(abs(c)), float(np.angle(c))))
    return out


def _wrap(a: float) -> float:
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def _steady_periods(ctx: Context) -> int:
    return 12 if ctx.quick else 30


def _steady(ctx: Context):
    """The paper's swimmer on its limit cycle (cached for the other sections)."""
    if "steady" not in ctx.cache:
        sw = paper_swimmer()
        u = classic(PAPER.b0, PAPER.omega)
        T = u.period
        assert T is not None  # classic() is periodic
        n = _steady_periods(ctx)
        tr = simulate(sw, u, (0, n * T), np.zeros(4), method=Dop853(rtol=1e-10, atol=1e-12),
                      points_per_period=200)
        ctx.cache["steady"] = (sw, u, T, tr)
    return ctx.cache["steady"]


def _fit():
    """Our red-loop fit of Mn_1 (computed once per process: :func:`magswim.design.paper_fit`)."""
    from ...design.magnetization import paper_fit

    return paper_fit()


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)
