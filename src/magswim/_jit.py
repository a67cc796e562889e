"""The numba compilation policy of magswim's integrator-facing kernels (one place).

Every compiled function of :mod:`magswim.fields`, :mod:`magswim.simulate` and the variational
equations of :mod:`magswim.analysis` is compiled with one of these option sets:

``KERNEL``
    ``fastmath={"contract", "arcp", "nsz"}``, ``error_model="numpy"``, ``cache=True``: every
    entry point (integrator drivers, the right-hand sides called from scipy, the field
    evaluator, the lockstep kernel).
``PARALLEL``
    ``KERNEL`` plus ``parallel=True`` (the batch loops over samples).
``INLINE``
    ``inline="always"`` and *no* floating-point options: helpers that numba inlines into their
    caller's IR (the field evaluator, the swimmer's right-hand side, the Runge-Kutta core, the
    step-size controller). Inlined code is compiled with its caller's options, so a flag declared
    on an inlined function would be dead; with one option set for every caller, the right-hand
    side has the same floating-point semantics whichever integrator (or scipy) evaluates it.

Why these flags:

* ``contract`` lets LLVM fuse ``a * b + c`` into FMA instructions (faster, and each fused
  operation is rounded once); ``arcp`` allows ``x / y -> x * (1 / y)`` (one ulp); ``nsz`` ignores
  the sign of zero. None of them reorders a computation.
* No ``reassoc``: sums are evaluated in the written order, so the Cody-Waite argument reduction
  of the lockstep sine (:func:`magswim.simulate._lanes.sincos`) stays exact and results do not
  depend on how the vectoriser happens to split a loop.
* No ``afn``: ``sin``, ``cos`` and ``pow`` stay the library's accurate functions.
* No ``nnan`` / ``ninf``: the integrators detect a state that blew up by ``math.isfinite`` on
  the error norm, which those flags would allow LLVM to fold away.
* ``error_model="numpy"``: a division by zero gives ``inf``/``nan`` (caught by that check)
  instead of raising, and costs no branch per division (which the lockstep kernel's vectorised
  loops need).

Kernels of :mod:`magswim.model` keep their own flags when called on their own; inside these
kernels they are inlined and follow this policy.
"""

from __future__ import annotations

from typing import Literal, TypedDict


class JitOptions(TypedDict, total=False):
    """The keyword arguments of ``numba.njit`` these option sets use (for the type checker)."""

    cache: bool
    fastmath: set[str]
    error_model: Literal["python", "numpy"]
    parallel: bool
    inline: Literal["never", "always"]


FASTMATH = frozenset({"contract", "arcp", "nsz"})

KERNEL: JitOptions = {"cache": True, "fastmath": set(FASTMATH), "error_model": "numpy"}
PARALLEL: JitOptions = {**KERNEL, "parallel": True}
INLINE: JitOptions = {"inline": "always"}

__all__ = ["FASTMATH", "INLINE", "KERNEL", "PARALLEL"]
