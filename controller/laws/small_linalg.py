"""Batched eigendecomposition and inverse of stacks of small matrices, without wrapper overhead.

`numpy.linalg.eig` is a Python wrapper around the generalised ufunc
`numpy.linalg._umath_linalg.eig`: it converts types, checks shapes and finiteness, enters an
errstate context and then scans the result to return real arrays when every eigenvalue is real.
For the stack of five 6 × 6 Hamiltonians of one control step that bookkeeping is a fifth of the
call, and this call is the largest single cost of the FT-SDRE. The control step builds H itself
(float64, finite, square), so it calls the gufunc directly and always gets complex arrays. The
gufunc is what numpy.linalg.eig calls (it has been there since numpy 1.8; numpy < 3 is pinned);
a test checks it against the public function. Non-convergence gives NaN, which the caller's
stability count catches. The same holds for the complex inverse of the eigenvector block, whose
singularity is the caller's "no stabilising solution".
"""

from __future__ import annotations

import numpy as np
from numpy.linalg import _umath_linalg
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def inv(U: ComplexArray) -> ComplexArray:
    """Inverse of each complex matrix of the stack; LinAlgError if one is singular."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        U_inv: ComplexArray = _umath_linalg.inv(U, signature="D->D")
    if not np.isfinite(U_inv).all():
        raise np.linalg.LinAlgError("singular matrix")
    return U_inv


def eig(H: FloatArray) -> tuple[ComplexArray, ComplexArray]:
    """Eigenvalues (..., n) and right eigenvectors (..., n, n) of real H, always complex."""
    with np.errstate(invalid="ignore"):
        lam, vec = _umath_linalg.eig(H, signature="d->DD")
    return lam, vec
