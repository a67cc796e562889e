"""Which magnetisations follow a rotating field? A stability map over (Mn_1, c2/c1).

Every cell is the dimensionless two-link swimmer (``L_1 = 1``, ``B0 = omega = 1``) with
``c_1 = Mn_1`` and ``c_2 = (c2/c1) Mn_1``; its Floquet multipliers say whether the 1:1 orbit
exists and is stable (the swimmer turns with the field) and how fast a disturbance dies out.
The map is drawn for the free swimmer and for the same swimmer towing a sphere of 0.1 link
lengths at its tail, and the step-out boundary of each is printed. Equal links turn as one rod,
which steps out at ``Mn_1 = 1/3`` exactly: the example checks the map against that.

Run: ``python examples/stability_map_design.py [--quick] [--out DIR]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from magswim.design import stability_map
from magswim.plotting.analysis import plot_stability_map


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true", help="a coarser grid")
    p.add_argument("--out", default="magswim-out/examples", help="output folder")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mn = np.geomspace(0.05, 2.0, 12 if args.quick else 30)
    ratio = np.linspace(0.5, 3.0, 6 if args.quick else 11)  # includes c2/c1 = 1
    maps = {"free": stability_map(mn, ratio, field="rotating"),
            "cargo": stability_map(mn, ratio, field="rotating", cargo_radius=0.1)}
    for name, m in maps.items():
        fig = plot_stability_map(m)
        fig.savefig(out / f"stability_map_{name}.png", dpi=110)
        steps = ", ".join(f"{r:.2f}: {s:.3g}" for r, s in zip(ratio, m.step_out(), strict=True))
        print(f"{name:5s} swimmer, step-out Mn_1 by c2/c1 -> {steps}")
    j = int(np.argmin(np.abs(ratio - 1.0)))
    follows = maps["free"].following[:, j]
    assert np.array_equal(follows, mn > 1 / 3), (mn, follows)  # the rod's closed form
    print(f"equal links follow exactly for Mn_1 > 1/3 on this grid; wrote "
          f"{out / 'stability_map_free.png'} and {out / 'stability_map_cargo.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
