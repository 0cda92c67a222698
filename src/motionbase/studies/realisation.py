"""State-space realisations of the studies' SISO transfer functions, without SciPy's signal package.

``import scipy.signal`` costs about a second (it loads most of SciPy), and every washout and MPC
built it for one function: the realisation below is ``scipy.signal.tf2ss``'s controller canonical
form, written out for the strictly proper case the studies use, with the same arithmetic
(``tests/test_realisation.py`` checks it bit for bit against SciPy).
"""

from __future__ import annotations

import numpy as np

# scipy.signal.normalize's rule: leading numerator coefficients this small are zeros
NEGLIGIBLE = 1e-14


def controller_canonical(num, den) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, c) with H(s) = c (sI − A)⁻¹ b for a strictly proper H(s) = num(s) / den(s).

    Parameters
    ----------
    num, den : array_like
        The polynomials' coefficients, highest power first.

    Returns
    -------
    A : ndarray
        (n, n): the first row −den[1:] / den[0], ones below the diagonal.
    b : ndarray
        (n,): the first unit vector.
    c : ndarray
        (n,): the numerator over den[0], padded with leading zeros to n.

    Raises
    ------
    ValueError
        A denominator of zeros, or a transfer function that is not strictly proper.
    """
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=np.float64)), "f")
    if den.size == 0:
        raise ValueError("a transfer function's denominator must have a nonzero coefficient")
    num = np.atleast_1d(np.asarray(num, dtype=np.float64)) / den[0]
    den = den / den[0]
    lead = 0
    while lead < num.size - 1 and abs(num[lead]) <= NEGLIGIBLE:
        lead += 1
    num = num[lead:]
    n = den.size - 1
    if num.size > n:
        raise ValueError("a transfer function here must be strictly proper (numerator degree below the denominator's)")
    A = np.zeros((n, n))
    A[0] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    b = np.zeros(n)
    b[0] = 1.0
    c = np.zeros(n)
    c[n - num.size :] = num
    return A, b, c
