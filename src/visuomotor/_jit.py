"""Numba compilation of the per-control-step kernels.

Every control step calls a dozen tiny linear-algebra routines on 3×3…8×6 matrices, where NumPy's per-call
overhead (≈1 µs each) dominates. The kernels that make up the hot path are written once, in plain NumPy style,
and compiled by numba (``cache=True``: compiled once per machine, then loaded from ``__pycache__``). The public
functions of each module are thin wrappers around them, so there is a single implementation.
"""

from __future__ import annotations

from numba import njit

#: decorator for hot-path kernels
jit = njit(cache=True, nogil=True)
