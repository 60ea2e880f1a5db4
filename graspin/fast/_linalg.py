"""Small dense linear algebra of the compiled kernels, in explicit loops on preallocated arrays.

Cholesky, triangular solves, LU with partial pivoting, Jacobi eigenvalues and SVD, and a
Householder null-space basis, each on the leading block of a work array (sizes 3-30), so that
one grasp's evaluation allocates nothing. :mod:`graspin.fast.kernels` builds the grasp stages
from them.
"""

from __future__ import annotations

import numpy as np

from graspin.fast._cache import _jit
from graspin.tolerances import PIVOT_TOL


@_jit
def _cholesky(A, n):
    """A[:n, :n] ← its lower Cholesky factor; False when not positive definite."""
    for j in range(n):
        s = A[j, j]
        for p in range(j):
            s -= A[j, p] * A[j, p]
        if not s > 0.0:  # also NaN
            return False
        d = np.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for p in range(j):
                s -= A[i, p] * A[j, p]
            A[i, j] = s / d
    return True


@_jit
def _forward(L, n, B, m):
    """B[:n, :m] ← L⁻¹ B for the lower-triangular L[:n, :n]."""
    for c in range(m):
        for i in range(n):
            s = B[i, c]
            for p in range(i):
                s -= L[i, p] * B[p, c]
            B[i, c] = s / L[i, i]


@_jit
def _lu_solve(A, n, B, m):
    """B[:n, :m] ← A⁻¹ B by LU with partial pivoting (A destroyed); False if nearly singular.

    Nearly singular: a pivot at or below PIVOT_TOL times A's largest entry (the exact path
    then decides whether the grasp is singular and names the finger).
    """
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(A[i, j]))
    tol = PIVOT_TOL * scale
    for j in range(n):
        p, best = j, abs(A[j, j])
        for i in range(j + 1, n):
            if abs(A[i, j]) > best:
                p, best = i, abs(A[i, j])
        if not best > tol:
            return False
        if p != j:
            for c in range(n):
                A[j, c], A[p, c] = A[p, c], A[j, c]
            for c in range(m):
                B[j, c], B[p, c] = B[p, c], B[j, c]
        for i in range(j + 1, n):
            f = A[i, j] / A[j, j]
            if f != 0.0:
                for c in range(j + 1, n):
                    A[i, c] -= f * A[j, c]
                for c in range(m):
                    B[i, c] -= f * B[j, c]
    for c in range(m):
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for p in range(i + 1, n):
                s -= A[i, p] * B[p, c]
            B[i, c] = s / A[i, i]
    return True


@_jit
def _rotation(cot2):
    """(c, s) of the Jacobi rotation that zeroes an off-diagonal entry, cot 2θ = ``cot2``."""
    if abs(cot2) > 1e150:
        t = 0.5 / cot2
    else:
        t = 1.0 / (abs(cot2) + np.sqrt(cot2 * cot2 + 1.0))
        if cot2 < 0.0:
            t = -t
    c = 1.0 / np.sqrt(t * t + 1.0)
    return c, t * c


@_jit
def _rotate_columns(A, n, p, q, c, s):
    """Columns p, q of A[:n] ← (c·a_p − s·a_q, s·a_p + c·a_q)."""
    for k in range(n):
        akp, akq = A[k, p], A[k, q]
        A[k, p] = c * akp - s * akq
        A[k, q] = s * akp + c * akq


@_jit
def _eigenvalues(A, n, out):
    """out[:n] ← the eigenvalues of the symmetric A[:n, :n], ascending (cyclic Jacobi; A destroyed).

    Jacobi rotations are accurate to rounding relative to ‖A‖, like LAPACK's ``syev``.
    """
    for _ in range(60):
        off, diag = 0.0, 0.0
        for i in range(n):
            diag += A[i, i] * A[i, i]
            for j in range(i + 1, n):
                off += A[i, j] * A[i, j]
        if not off > 1e-34 * (diag + off):
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                c, s = _rotation((A[q, q] - A[p, p]) / (2.0 * apq))
                _rotate_columns(A, n, p, q, c, s)
                for k in range(n):  # and the rows: A ← Jᵗ A J
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
                A[p, q] = 0.0
                A[q, p] = 0.0
    for i in range(n):
        out[i] = A[i, i]
    for i in range(1, n):  # insertion sort: n ≤ 30
        v = out[i]
        j = i - 1
        while j >= 0 and out[j] > v:
            out[j + 1] = out[j]
            j -= 1
        out[j + 1] = v


@_jit
def _right_singular(U, rows, cols, V, sigma):
    """One-sided Jacobi SVD of U[:rows, :cols] (destroyed).

    V ← the right singular vectors (columns), sigma ← the singular values (unsorted, matching
    V's columns). Accurate to rounding relative to each singular value, so ranks agree with
    LAPACK's SVD.
    """
    for i in range(cols):
        for j in range(cols):
            V[i, j] = 1.0 if i == j else 0.0
    # a column below rounding of the whole is left alone: rotating noise never converges
    tiny = 0.0
    for i in range(rows):
        for j in range(cols):
            tiny += U[i, j] * U[i, j]
    tiny *= 1e-32
    for _ in range(60):
        rotated = False
        for p in range(cols - 1):
            for q in range(p + 1, cols):
                alpha, beta, gamma = 0.0, 0.0, 0.0
                for i in range(rows):
                    alpha += U[i, p] * U[i, p]
                    beta += U[i, q] * U[i, q]
                    gamma += U[i, p] * U[i, q]
                if not abs(gamma) > 1e-16 * np.sqrt(alpha * beta) or min(alpha, beta) <= tiny:
                    continue
                rotated = True
                c, s = _rotation((beta - alpha) / (2.0 * gamma))
                _rotate_columns(U, rows, p, q, c, s)
                _rotate_columns(V, cols, p, q, c, s)
        if not rotated:
            break
    for j in range(cols):
        s = 0.0
        for i in range(rows):
            s += U[i, j] * U[i, j]
        sigma[j] = np.sqrt(s)


@_jit
def _null_basis(A, r, p, Q, v):
    """Q[:p, r:p] ← an orthonormal basis of the null space of A[:r, :p] (rows independent).

    Householder QR of Aᵗ = Q R; A is destroyed (it holds Aᵗ's reduction in its transpose).
    """
    for i in range(p):
        for j in range(p):
            Q[i, j] = 1.0 if i == j else 0.0
    for j in range(r):
        norm = 0.0
        for i in range(j, p):
            norm += A[j, i] * A[j, i]
        norm = np.sqrt(norm)
        if norm == 0.0:
            continue
        alpha = -norm if A[j, j] >= 0.0 else norm
        vv = 0.0
        for i in range(j, p):
            v[i] = A[j, i]
        v[j] -= alpha
        for i in range(j, p):
            vv += v[i] * v[i]
        if vv == 0.0:
            continue
        for row in range(j, r):  # the remaining columns of Aᵗ
            d = 0.0
            for i in range(j, p):
                d += v[i] * A[row, i]
            d *= 2.0 / vv
            for i in range(j, p):
                A[row, i] -= d * v[i]
        for row in range(p):  # Q ← Q H_j
            d = 0.0
            for i in range(j, p):
                d += Q[row, i] * v[i]
            d *= 2.0 / vv
            for i in range(j, p):
                Q[row, i] -= d * v[i]
