"""The compiled kernels' small dense linear algebra and contact frames, one helper at a time.

Each helper of :mod:`graspin.fast._linalg` and :mod:`graspin.fast.kernels` is called directly
(numba compiles it for float64 arrays) on matrices placed in larger work arrays padded with NaN,
so that a helper reading or writing outside its ``[:n, :n]`` block shows up, and is checked
against an independent reference:

- ``_cholesky``: the lower factor equals ``np.linalg.cholesky``; False when not positive
  definite (indefinite, semidefinite, NaN);
- ``_forward``: L⁻¹ B equals ``scipy.linalg.solve_triangular``;
- ``_lu_solve``: A⁻¹ B equals ``np.linalg.solve`` (LAPACK ``gesv``), also where partial
  pivoting must swap rows; False for a pivot at or below 1e-13 of the largest entry;
- ``_eigenvalues``: equal ``np.linalg.eigvalsh`` (LAPACK ``syevd``) to 1e-13‖A‖, ascending;
- ``_right_singular``: the singular values equal ``np.linalg.svd``'s to 1e-13 of the largest,
  V is orthonormal, U V has orthogonal columns of norms sigma, and the rank at 1e-9 of the
  largest equals ``np.linalg.matrix_rank``'s;
- ``_null_basis``: Q is orthogonal, Qᵗ Aᵗ is upper triangular (a QR of Aᵗ), so Q[:, r:] is an
  orthonormal basis of A's null space;
- ``_frame``: equals :func:`graspin.spatial.frame_from_normal`, tie-breaks of the default
  tangent included; False for a zero or NaN normal and a tangent parallel to the normal.
"""

import numpy as np
import pytest
from scipy.linalg import solve_triangular

from graspin.fast import _linalg, kernels
from graspin.spatial import frame_from_normal

EPS_REL = 1e-13  # rounding of these O(n³) algorithms on n ≤ 16, with a wide margin


def padded(A, extra=(2, 3)):
    """A copy of A in the top-left corner of a larger C-contiguous array filled with NaN."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    W = np.full((A.shape[0] + extra[0], A.shape[1] + extra[1]), np.nan)
    W[: A.shape[0], : A.shape[1]] = A
    return W


def assert_padding_untouched(W, rows, cols):
    """Every entry of the work array W outside W[:rows, :cols] is still NaN."""
    outside = np.ones(W.shape, dtype=bool)
    outside[:rows, :cols] = False
    assert np.isnan(W[outside]).all()


def orthogonal(rng, n):
    """A random orthogonal n×n matrix (QR of a Gaussian matrix)."""
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return Q


def conditioned(rng, n, cond=10.0):
    """A random nonsymmetric n×n matrix with singular values spread over [1, cond]."""
    return orthogonal(rng, n) @ np.diag(np.geomspace(1.0, cond, n)) @ orthogonal(rng, n).T


# -- _cholesky -------------------------------------------------------------------------------
@pytest.mark.parametrize("n", range(1, 13))
def test_cholesky_equals_lapack(n):
    rng = np.random.default_rng(100 + n)
    M = rng.standard_normal((n, n))
    A = M @ M.T + 0.1 * np.eye(n)
    W = padded(A)
    assert _linalg._cholesky(W, n)
    L = np.linalg.cholesky(A)
    np.testing.assert_allclose(np.tril(W[:n, :n]), L, rtol=0, atol=EPS_REL * np.abs(L).max())
    assert_padding_untouched(W, n, n)


@pytest.mark.parametrize(
    "A",
    [
        [[1.0, 2.0], [2.0, 1.0]],  # eigenvalues 3, -1
        [[-1.0]],
        [[1.0, 1.0], [1.0, 1.0]],  # semidefinite: a zero pivot
        [[4.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1e-300]],
        [[1.0, 0.0], [0.0, np.nan]],
        [[np.nan, 0.0], [0.0, 1.0]],
    ],
    ids=["indefinite", "negative", "semidefinite", "tiny-negative", "nan-last", "nan-first"],
)
def test_cholesky_rejects_not_positive_definite(A):
    A = np.array(A)
    assert not _linalg._cholesky(padded(A), A.shape[0])


# -- _forward --------------------------------------------------------------------------------
@pytest.mark.parametrize(("n", "m"), [(1, 1), (2, 3), (5, 1), (6, 6), (9, 2), (12, 7)])
def test_forward_equals_solve_triangular(n, m):
    rng = np.random.default_rng(200 + 13 * n + m)
    L = np.tril(rng.standard_normal((n, n)), -1) + np.diag(rng.uniform(1.0, 3.0, n))
    B = rng.standard_normal((n, m))
    WL = padded(L)
    WL[:n, :n][np.triu_indices(n, 1)] = np.nan  # the strict upper triangle is not read
    WB = padded(B)
    _linalg._forward(WL, n, WB, m)
    X = solve_triangular(L, B, lower=True)
    np.testing.assert_allclose(WB[:n, :m], X, rtol=0, atol=EPS_REL * np.abs(X).max())
    assert_padding_untouched(WB, n, m)


# -- _lu_solve -------------------------------------------------------------------------------
def _lu_cases():
    rng = np.random.default_rng(300)
    cases = []
    for n in (1, 2, 3, 5, 8, 12):
        cases.append(pytest.param(conditioned(rng, n), id=f"nonsymmetric-{n}"))
        Q = orthogonal(rng, n)
        values = np.geomspace(1.0, 10.0, n) * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
        cases.append(pytest.param(Q @ np.diag(values) @ Q.T, id=f"indefinite-{n}"))
        if n > 1:
            A = conditioned(rng, n)
            np.fill_diagonal(A, 0.0)  # the first pivot must come from another row
            cases.append(pytest.param(A, id=f"zero-diagonal-{n}"))
    cases.append(pytest.param(np.array([[0.0, 1.0], [1.0, 0.0]]), id="swap-2"))
    swap3 = np.array([[0.0, 2.0, 1.0], [1.0, 0.0, 3.0], [2.0, 1.0, 0.0]])
    cases.append(pytest.param(swap3, id="swap-3"))
    cases.append(pytest.param(np.array([[1e-20, 1.0], [1.0, 1.0]]), id="tiny-leading-pivot"))
    return cases


@pytest.mark.parametrize("A", _lu_cases())
def test_lu_solve_equals_lapack(A):
    n = A.shape[0]
    assert np.linalg.cond(A) < 100.0  # so both solutions are accurate to ~1e-14
    rng = np.random.default_rng(301 + n)
    m = 1 + n % 3
    B = rng.standard_normal((n, m))
    WA, WB = padded(A), padded(B)
    assert _linalg._lu_solve(WA, n, WB, m)
    X = np.linalg.solve(A, B)
    np.testing.assert_allclose(WB[:n, :m], X, rtol=0, atol=EPS_REL * np.abs(X).max())
    assert_padding_untouched(WB, n, m)
    assert_padding_untouched(WA, n, n)


@pytest.mark.parametrize(
    ("A", "solvable"),
    [
        ([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [1.0, 2.0, 3.0]], False),  # two equal rows
        ([[0.0, 0.0], [0.0, 0.0]], False),
        ([[1.0, 1.0], [1.0, 1.0 + 2.0**-47]], False),  # last pivot 7.1e-15 of the largest
        ([[1.0, 1.0], [1.0, 1.0 + 2.0**-40]], True),  # last pivot 9.1e-13 of the largest
        (np.diag([1e6, 1.0, 1e-8]), False),  # 1e-14 relative, though not small absolutely
        (np.diag([1e6, 1.0, 1e-6]), True),  # 1e-12 relative
        (np.diag([1.0, 1.0, 1e-13]), False),  # exactly at the tolerance: not above it
    ],
    ids=["equal-rows", "zero", "pivot-7e-15", "pivot-9e-13", "diag-1e-14", "diag-1e-12",
         "diag-at-tol"],
)
def test_lu_solve_pivot_tolerance(A, solvable):
    A = np.array(A)
    n = A.shape[0]
    B = np.arange(1.0, n + 1.0)[:, None]
    WB = padded(B)
    assert _linalg._lu_solve(padded(A), n, WB, 1) is solvable
    if solvable:  # exactly representable cases: the solution is that of LAPACK
        X = np.linalg.solve(A, B)
        np.testing.assert_allclose(WB[:n, :1], X, rtol=EPS_REL, atol=0)


# -- _eigenvalues ----------------------------------------------------------------------------
def _symmetric_cases():
    rng = np.random.default_rng(400)
    cases = []
    for n in range(1, 17):
        M = rng.standard_normal((n, n))
        cases.append(pytest.param((M + M.T) / 2, id=f"random-{n}"))
    for n, values in [
        (4, [2.0, 2.0, 2.0, -1.0]),
        (6, [-3.0, -3.0, 0.0, 0.0, 5.0, 5.0]),
        (9, [1.0] * 9),
        (12, [0.0] * 5 + [1e-3] * 3 + [7.0] * 4),
    ]:
        Q = orthogonal(rng, n)
        cases.append(pytest.param(Q @ np.diag(values) @ Q.T, id=f"repeated-{n}"))
    cases.append(pytest.param(np.zeros((5, 5)), id="zero-5"))
    cases.append(pytest.param(np.diag([3.0, -1.0, 0.0, 2.0, -7.0, 3.0]), id="diagonal-6"))
    M = rng.standard_normal((8, 8))
    cases.append(pytest.param(1e8 * (M + M.T), id="scaled-1e8"))
    return cases


@pytest.mark.parametrize("A", _symmetric_cases())
def test_eigenvalues_equal_lapack(A):
    n = A.shape[0]
    W = padded(A)
    out = np.full(n + 2, np.nan)
    _linalg._eigenvalues(W, n, out)
    expected = np.linalg.eigvalsh(A)
    scale = max(np.linalg.norm(A, 2), 1e-300)
    np.testing.assert_allclose(out[:n], expected, rtol=0, atol=EPS_REL * scale)
    assert np.all(np.diff(out[:n]) >= 0.0)
    assert np.isnan(out[n:]).all()
    assert_padding_untouched(W, n, n)


# -- _right_singular -------------------------------------------------------------------------
def _singular_cases():
    rng = np.random.default_rng(500)
    cases = []
    for rows, cols in [(1, 1), (3, 3), (6, 6), (10, 6), (24, 6), (12, 9)]:
        cases.append(pytest.param(rng.standard_normal((rows, cols)), id=f"full-{rows}x{cols}"))
    for rows, cols in [(1, 3), (3, 6), (5, 6)]:
        cases.append(pytest.param(rng.standard_normal((rows, cols)), id=f"wide-{rows}x{cols}"))
    for rows, cols, rank in [(8, 6, 3), (12, 6, 5), (6, 6, 1)]:
        U = rng.standard_normal((rows, rank)) @ rng.standard_normal((rank, cols))
        cases.append(pytest.param(U, id=f"rank{rank}-{rows}x{cols}"))
    U = rng.standard_normal((9, 6))
    U[:, 4] = U[:, 1]  # two equal columns
    U[:, 5] = 0.0  # and a zero one
    cases.append(pytest.param(U, id="equal-and-zero-columns"))
    cases.append(pytest.param(np.zeros((4, 6)), id="zero"))
    U = rng.standard_normal((12, 6)) @ np.diag([1.0, 1e-2, 1e-4, 1e-6, 1.0, 3.0])
    cases.append(pytest.param(U, id="graded"))
    return cases


@pytest.mark.parametrize("U", _singular_cases())
def test_right_singular_equals_lapack(U):
    rows, cols = U.shape
    WU = padded(U)
    WV = np.full((cols + 2, cols + 3), np.nan)  # all of V[:cols, :cols] is written
    sigma = np.full(cols + 1, np.nan)
    _linalg._right_singular(WU, rows, cols, WV, sigma)
    assert_padding_untouched(WU, rows, cols)
    assert_padding_untouched(WV, cols, cols)
    assert np.isnan(sigma[cols:]).all()
    s, V = sigma[:cols], WV[:cols, :cols]

    expected = np.zeros(cols)  # LAPACK gives min(rows, cols) values; the rest are zero
    expected[: min(rows, cols)] = np.linalg.svd(U, compute_uv=False)
    smax = expected.max()
    np.testing.assert_allclose(np.sort(s)[::-1], expected, rtol=0, atol=EPS_REL * smax)
    np.testing.assert_allclose(V.T @ V, np.eye(cols), rtol=0, atol=EPS_REL)
    UV = U @ V
    np.testing.assert_allclose(UV.T @ UV, np.diag(s**2), rtol=0, atol=EPS_REL * smax**2)
    tol = kernels.RANK_TOL * smax
    assert np.count_nonzero(s > tol) == np.linalg.matrix_rank(U, tol=tol)


# -- _null_basis -----------------------------------------------------------------------------
def _null_cases():
    rng = np.random.default_rng(600)
    cases = [
        pytest.param(rng.standard_normal((r, p)), id=f"random-{r}x{p}")
        for r, p in [(1, 2), (1, 6), (2, 3), (3, 7), (5, 6), (4, 12), (11, 12)]
    ]
    axes = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    cases.append(pytest.param(axes, id="axes"))
    negative = np.array([[-2.0, 1.0, 0.0], [0.0, -1.0, 3.0]])
    cases.append(pytest.param(negative, id="negative-leading"))
    cases.append(pytest.param(np.zeros((0, 5)), id="r=0"))
    cases.append(pytest.param(rng.standard_normal((4, 4)), id="r=p"))
    cases.append(pytest.param(np.array([[-3.0]]), id="r=p=1"))
    return cases


@pytest.mark.parametrize("A", _null_cases())
def test_null_basis_is_a_qr_of_the_transpose(A):
    r, p = A.shape
    WA = padded(A, extra=(1, 2))
    WQ = np.full((p + 1, p + 1), np.nan)
    v = np.full(p + 1, np.nan)
    _linalg._null_basis(WA, r, p, WQ, v)
    assert_padding_untouched(WQ, p, p)
    Q = WQ[:p, :p]
    np.testing.assert_allclose(Q.T @ Q, np.eye(p), rtol=0, atol=EPS_REL)
    scale = max(np.abs(A).max(initial=0.0), 1.0)
    R = Q.T @ A.T  # upper triangular: Aᵗ = Q R
    np.testing.assert_allclose(np.tril(R, -1), 0.0, rtol=0, atol=EPS_REL * scale)
    Z = Q[:, r:]
    assert Z.shape == (p, p - r)
    np.testing.assert_allclose(A @ Z, 0.0, rtol=0, atol=EPS_REL * scale)
    if r == 0:
        np.testing.assert_array_equal(Q, np.eye(p))


# -- _frame ----------------------------------------------------------------------------------
def kernel_frame(normal, tangent=None):
    """_frame's result (R, ok) for a normal and an optional tangent hint."""
    R = np.full((3, 3), np.nan)
    t = np.zeros(3) if tangent is None else np.asarray(tangent, dtype=float)
    ok = kernels._frame(np.asarray(normal, dtype=float), t, tangent is not None, R)
    return R, ok


def _normals():
    rng = np.random.default_rng(700)
    random = [rng.standard_normal(3) * 10.0 ** rng.uniform(-3, 3) for _ in range(12)]
    axes = [s * e for e in np.eye(3) for s in (1.0, -1.0)]
    ties = [np.ones(3) / np.sqrt(3), np.array([1.0, -1.0, -1.0]) / np.sqrt(3),
            np.array([0.0, 1.0, 1.0]) / np.sqrt(2), np.array([1.0, 0.0, 1.0]) / np.sqrt(2),
            np.array([1.0, 1.0, 0.0]) / np.sqrt(2), np.array([2.0, 1.0, 1.0]),
            np.array([-1.0, 1.0, 2.0]), np.array([3.0, -2.0, 2.0])]
    return random + axes + ties


@pytest.mark.parametrize("normal", _normals(), ids=lambda n: np.array2string(n, precision=2))
@pytest.mark.parametrize("with_tangent", [False, True], ids=["default", "tangent"])
def test_frame_equals_frame_from_normal(normal, with_tangent):
    tangent = None
    if with_tangent:
        tangent = np.random.default_rng(701).standard_normal(3)
    R, ok = kernel_frame(normal, tangent)
    assert ok
    expected = frame_from_normal(normal / np.linalg.norm(normal), tangent)
    np.testing.assert_allclose(R, expected, rtol=0, atol=1e-14)


def test_frame_default_tangent_takes_the_first_least_aligned_axis():
    """The default l lies in the plane of n and the first axis of least |n_i| (np.argmin)."""
    for normal, axis in [((1, 1, 1), 0), ((0, 1, 1), 0), ((1, 0, 1), 1), ((1, 1, 0), 2),
                         ((1, 0, 0), 1), ((0, 0, 1), 0), ((2, 1, 1), 1), ((2, 2, 1), 2)]:
        R, ok = kernel_frame(normal)
        assert ok
        assert R[:, 1] @ np.eye(3)[axis] == pytest.approx(0.0, abs=1e-15)  # m ⊥ that axis
        assert R[:, 0] @ np.eye(3)[axis] > 0.0


@pytest.mark.parametrize(
    ("normal", "tangent"),
    [
        ((0.0, 0.0, 0.0), None),
        ((1e-13, 0.0, 0.0), None),
        ((np.nan, 0.0, 1.0), None),
        ((0.0, 0.0, np.nan), (1.0, 0.0, 0.0)),
        ((0.3, -0.4, 1.2), (0.3, -0.4, 1.2)),
        ((0.3, -0.4, 1.2), (-0.75, 1.0, -3.0)),  # antiparallel, another length
        ((0.0, 0.0, 1.0), (0.0, 0.0, 1e-3)),
        ((0.0, 1.0, 0.0), (np.nan, 0.0, 0.0)),
    ],
    ids=["zero", "tiny", "nan", "nan-with-tangent", "parallel", "antiparallel",
         "parallel-short", "nan-tangent"],
)
def test_frame_rejects_bad_frames(normal, tangent):
    _, ok = kernel_frame(normal, tangent)
    assert not ok


def test_used_friction_equals_friction_used():
    # The kernel's α is graspin.contacts.friction.friction_used's, edge cases included: no load, a
    # contact that does not press (f_n = 0, f_n < 0), a zero friction coefficient, torsion.
    from graspin.contacts.friction import friction_used
    from graspin.contacts.models import PointContact, SoftFinger

    rng = np.random.default_rng(7)
    cases = [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.1, 0.0, 0.0, 0.0),
             (0.0, 0.0, -1.0, 0.0), (0.0, 0.0, 1.0, 0.02), (0.0, 0.0, 0.0, 0.02)]
    cases += [tuple(x) for x in rng.normal(size=(200, 4)) * [1, 1, 2, 0.02]]
    for fl, fm, fn, mn in cases:
        for mu, torsion in [(0.5, None), (0.0, None), (0.5, 0.01), (0.8, 0.0)]:
            model = PointContact(mu) if torsion is None else SoftFinger(mu, torsion)
            lam = [fl, fm, -fn] if torsion is None else [fl, fm, -fn, mn]
            expected = friction_used(model, lam)
            got = kernels._friction_used(fl, fm, fn, 0.0 if torsion is None else mn, mu,
                                         -1.0 if torsion is None else torsion)
            assert got == expected or (np.isinf(got) and np.isinf(expected)), (lam, mu)
