"""Integration in chunks of stops with progress reports (shared by :func:`simulate` and the
nonlocal path, :mod:`magswim.simulate.nonlocal_path`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def in_chunks(run: Callable[[np.ndarray, int, int, np.ndarray], tuple[np.ndarray, dict]],
              q0: np.ndarray, save_mask: np.ndarray,
              progress: Callable[[float], None]) -> tuple[np.ndarray, dict]:
    """Integrate through the stops in at most 100 chunks, reporting ``progress(fraction)`` after
    each; the state carries over exactly from one chunk to the next.

    ``run(y, i0, i1, sub_save)`` integrates from the state ``y`` at stop ``i0`` to stop ``i1``
    and returns ``(states, statistics)`` at the stops ``i0..i1`` where ``sub_save`` (the chunk's
    slice of ``save_mask`` with its first and last stops set) is True. Returns the states at
    the saved stops ``(n_saved, n)`` and the summed statistics.
    """
    n_stops = save_mask.shape[0]
    n_chunks = int(min(100, n_stops - 1))
    edges = np.unique(np.linspace(0, n_stops - 1, n_chunks + 1).round().astype(int))
    parts = []
    stats: dict = {}
    y = q0
    for c, (i0, i1) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        # the chunk returns its first and last states (the last carries over); the rows that
        # were not asked for, and the first row after the first chunk, are dropped
        sub_save = save_mask[i0:i1 + 1].copy()
        sub_save[0] = sub_save[-1] = True
        o, st = run(y, int(i0), int(i1), sub_save)
        y = o[-1].copy()
        wanted = save_mask[i0:i1 + 1][sub_save]
        if c > 0:
            wanted[0] = False
        parts.append(o[wanted])
        for k, v in st.items():
            stats[k] = stats.get(k, 0) + v if isinstance(v, int | float) else v
        progress((c + 1) / (len(edges) - 1))
    return np.concatenate(parts), stats
