"""magswim: design, simulate and drive ferromagnetic low-Reynolds-number swimmers."""

import os as _os

# numba's OpenMP threading layer busy-waits between parallel regions by default, which costs
# milliseconds per parallel call on a loaded machine; passive waiting costs microseconds.
# setdefault: a user's own choice wins. Must happen before the first parallel numba call.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
