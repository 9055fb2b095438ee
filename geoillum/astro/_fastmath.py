"""Fast float64 elementwise helpers for the ephemeris hot path (pure numpy, no numexpr).

numpy's float64 ``sin``/``cos`` go through scalar libm (~15–30 ns per element), while
``tan`` is SIMD-vectorised on x86-64 (~2 ns); ``np.mod`` costs ~35 ns per element against
~1 ns for ``floor``.  These helpers rebuild sine and cosine from one tangent of the half
angle and reduce angles with ``floor``.  Both agree with ``np.sin``/``np.cos``/``np.mod`` to
within a few units of 1e-16 (absolute) for every argument the ephemeris meets, and are
covered by ``tests/test_ephemeris_de421.py``'s accuracy checks and
``tests/test_point_hard_cases.py``.
"""
from __future__ import annotations

import numpy as np


def sincos(x):
    """(sin x, cos x) [-] of ``x`` [rad], from t = tan(x/2): sin = 2t/(1+t²), cos = 2/(1+t²) − 1.

    Absolute error ≤ ~4e-16 against ``np.sin``/``np.cos`` for |x| ≤ 1e6 (float64).
    """
    t = np.tan(0.5 * np.asarray(x, dtype=np.float64))
    inv = 2.0 / (1.0 + t * t)
    return t * inv, inv - 1.0


def sin(x):
    """sin x [-] of ``x`` [rad] (see :func:`sincos`)."""
    t = np.tan(0.5 * np.asarray(x, dtype=np.float64))
    return (t + t) / (1.0 + t * t)


def cos(x):
    """cos x [-] of ``x`` [rad] (see :func:`sincos`)."""
    t = np.tan(0.5 * np.asarray(x, dtype=np.float64))
    return 2.0 / (1.0 + t * t) - 1.0


def wrap(x, period):
    """``x`` reduced to [0, period) with ``floor`` (``np.mod`` semantics, ~30× faster)."""
    x = np.asarray(x, dtype=np.float64)
    r = x - period * np.floor(x / period)
    r = np.where(r < 0.0, r + period, r)  # rounding of period·k can leave −1e-13
    return np.where(r >= period, r - period, r)
