"""Vectorised first-order linear recurrences.

Every discrete-time law in this package (the gradient laws (34), the filter
(11), running variances) has the form

    x[k] = a[k] x[k-1] + b[k],        x[-1] = x0,

with 0 <= a[k] <= 1. A Python loop over k is the obvious implementation and
the slow one. :func:`linear_recurrence` evaluates it as a blocked scan: a
short loop over the 8 positions inside blocks of 8 samples, vectorised
across all blocks, then the same recurrence, recursively, over the block
carries, then one vectorised correction. The work is O(n) numpy
operations, the Python overhead O(log n), and the result matches the
sequential loop to rounding (both are sums of the same non-negative-weighted
terms; no quantity grows, since |a| <= 1).
"""

from __future__ import annotations

import numpy as np

_BLOCK = 8
_SEQUENTIAL_BELOW = 64


def linear_recurrence(a: np.ndarray, b: np.ndarray, x0: complex | float = 0.0) -> np.ndarray:
    """Solve x[k] = a[k] x[k-1] + b[k] for k = 0..n-1 with x[-1] = x0.

    Parameters
    ----------
    a : ndarray (n,)
        Real decay factors, expected in [0, 1].
    b : ndarray (n,)
        Inputs, real or complex.
    x0 : float or complex
        State before the first sample.

    Returns
    -------
    ndarray (n,)
        The sequence x, of the dtype of ``b`` (complex if ``b`` or ``x0`` is).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b)
    dtype = np.result_type(b.dtype, np.asarray(x0).dtype, np.float64)
    n = a.shape[0]
    if n < _SEQUENTIAL_BELOW:
        return _sequential(a, b.astype(dtype, copy=False), x0)
    m = -(-n // _BLOCK)
    pad = m * _BLOCK - n
    # Rows are blocks of _BLOCK consecutive samples; padding with the identity
    # step (a = 1, b = 0) makes the last block whole.
    A = np.concatenate((a, np.ones(pad))).reshape(m, _BLOCK)
    B = np.concatenate((b.astype(dtype, copy=False), np.zeros(pad, dtype))).reshape(m, _BLOCK)
    # Local scan inside every block at once, from zero state (in place in B),
    # and the product of a since the block start (in place in A).
    for c in range(1, _BLOCK):
        B[:, c] += A[:, c] * B[:, c - 1]
        A[:, c] *= A[:, c - 1]
    # Carries: the state at the end of each block, the same recurrence m long.
    ends = linear_recurrence(A[:, -1], B[:, -1], x0)
    starts = np.empty(m, dtype=dtype)
    starts[0] = x0
    starts[1:] = ends[:-1]
    B += A * starts[:, None]
    return B.reshape(-1)[:n]


def _sequential(a: np.ndarray, b: np.ndarray, x0: complex | float) -> np.ndarray:
    out = []
    x = x0
    for ak, bk in zip(a.tolist(), b.tolist()):
        x = ak * x + bk
        out.append(x)
    return np.array(out, dtype=b.dtype)
