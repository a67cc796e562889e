"""The synthetic test scene of the tracker: a translating, undulating N-link swimmer.

:func:`demo_trajectory` gives poses ``(x, y, theta_1..theta_N)`` [m, rad], shape
(n_frames, 2 + N), at ``fps`` [1/s], with link lengths (N,) [m] and width [m]; rendered with
:func:`magswim.lab.render.render_frames` it is the scene of the tracking tests
(tests/lab/test_tracking.py) and benchmarks (benchmarks/bench_tracking.py,
benchmarks/bench_lab.py).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["demo_trajectory"]


def demo_trajectory(
    n_frames: int = 120, fps: float = 30.0, n_links: int = 2
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """A translating, undulating test trajectory.

    For N = 2: ``theta_1 = 0.35 sin(w t - 1.817) + psi(t)``,
    ``theta_2 = 0.53 sin(w t - 0.7186) + psi(t)`` with ``w = 2 pi`` rad/s and a slow
    heading drift ``psi = 0.25 t``; the head moves from (-9, -3) mm at 4 mm/s
    along x and 1.5 mm/s along y.  Links are 4 mm long, 0.6 mm thick.

    Returns
    -------
    poses : ndarray, shape (n_frames, 2 + N) [m, rad]
    lengths : ndarray, shape (N,) [m]
    width : float [m]
    """
    t = np.arange(n_frames) / fps
    w = 2 * np.pi
    amps = np.array([0.35, 0.53, 0.45, 0.4, 0.35, 0.3])
    phases = np.array([-1.817, -0.7186, 0.4, 1.5, 2.6, 3.7])
    if not 1 <= n_links <= amps.size:
        raise ValueError(f"n_links = {n_links} must be in [1, {amps.size}]")
    psi = 0.25 * t
    th = amps[:n_links] * np.sin(w * t[:, None] + phases[:n_links]) + psi[:, None]
    x = -9e-3 + 4e-3 * t
    y = -3e-3 + 1.5e-3 * t
    lengths = np.full(n_links, 4e-3)
    return np.column_stack([x, y, th]), lengths, 0.6e-3
