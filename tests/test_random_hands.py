"""Property suite on random hands nobody picked (tests/random_hands.py): URDF, MJCF, models.

For each seeded hand (2–5 fingers, 2–7 revolute or prismatic joints each, random axes and
offsets, sphere fingertips), loaded in turn from URDF text, MJCF text or a Pinocchio model, at a
random configuration, with fingertip contacts on the tip spheres and the object's outward
normals (see random_hands.py), under seven contact models (and soft curved pads on a few):

(a) ``graspin stiffness`` on a grasp file of it prints K, or exits 2 with one clear error line,
    never a traceback; when the Python API computes K at the file's forces the command prints
    it, and no analysis of its report fails; the URDF's and the MJCF's files give one K;
(b) K at squeezing forces equals the quasi-static solver's central differences (the method and
    tolerance of tests/test_geometric_stiffness.py), also with two contacts per finger; the
    structural K equals G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ where the contacts are compliant (Cutkosky &
    Kao); K about a moved origin is the adjoint congruence; the batch kernel and an evaluator
    whose contacts ride on the links give the same K;
(c) the internal-force QP agrees with quadprog (optimum and place) and HiGHS (feasibility, and
    the optimum of the sum_normal LP): no false infeasibility, no false optimum;
(d) every re-optimising slip LP (the nine directions of the CLI) agrees with HiGHS on the same
    LP written here, with the dual simplex and the interior-point method; every passive slip
    load puts its contact on its limit;
(e) with every tip touching a sphere, find_contacts finds the generated contacts and a grasp
    file's ``[object]`` gives the K of the listed contacts;
(f) at the critical load K is singular, has no compliance, and the stability verdict flips.

Grasps that are genuinely singular or infeasible must raise a graspin error, never give a number.
"""

from __future__ import annotations

import functools
import json
import os
import warnings

import numpy as np
import pinocchio as pin
import pytest
import quadprog
from random_hands import (
    EXTRA_MODEL_NAMES,
    FINGERS,
    FORMATS,
    JOINTS,
    MODEL_NAMES,
    continuous_configuration,
    continuous_urdf_text,
    grasp_toml,
    mjcf_text,
    random_case,
    random_hand_spec,
    tip_centres,
    urdf_text,
    with_link_contacts,
)
from scipy.optimize import linprog

from graspin import (
    Contact,
    ConvergenceError,
    ForceLimits,
    Grasp,
    GraspinError,
    GraspinWarning,
    Hand,
    InfeasibleError,
    QuasiStaticSolver,
    SingularGraspError,
    StiffnessEvaluator,
    active_slip,
    batch_stiffness,
    build_internal_force_qp,
    find_contacts,
    passive_slip,
    select_internal_forces,
)
from graspin.__main__ import main
from graspin.forces.margins import SLIP_DIRECTIONS
from graspin.forces.qp import INFINITY

#: Seeds 0..29 by default (about a minute of one core for the whole file); a larger sweep:
#: GRASPIN_RANDOM_HANDS=30:230 pytest tests/test_random_hands.py
SEEDS = range(*(int(x) for x in os.environ.get("GRASPIN_RANDOM_HANDS", "0:30").split(":")))
N_HANDS = len(SEEDS)
FD_STEP = 1e-6  # times the grasp size [m], as in tests/test_geometric_stiffness.py
TOL = 1e-6
#: The QP and LP settings of the grasp files written here: every tip presses with ≥ 1 N, the
#: joints stay within the URDF's effort limits, the object weighs 50 g.
MIN_NORMAL = 1.0  # [N]
WEIGHT = np.array([0.0, 0.0, -0.4905, 0.0, 0.0, 0.0])  # [N; N·m about O]
MAX_LOAD = 1e6  # active_slip's default cap on s


#: The same RNG seeds again with the models outside the cycle of models (a few hands each).
EXTRA = [(seed, name) for name in EXTRA_MODEL_NAMES for seed in SEEDS[:7]]
WITH_EXTRA = [(seed, None) for seed in SEEDS] + EXTRA
#: The RNG seeds again with two contacts on each finger of 3 or more joints (tip and middle
#: link), rolling models left out: their solver differentiates by finite differences (slow), and a
#: rolling phalanx is the tip's case again.
LINKS = [
    (seed, "two per finger")
    for seed in SEEDS
    if "rolling" not in MODEL_NAMES[seed % len(MODEL_NAMES)]
]


@functools.cache
def case(seed: int, variant: str | None = None):
    """The grasp of ``seed``, its hand loaded from URDF, MJCF or a Pinocchio model in turn.

    ``variant``: a contact model's name (:data:`EXTRA`), or "two per finger" (:data:`LINKS`).
    """
    fmt = FORMATS[seed % len(FORMATS)]
    if variant == "two per finger":
        return with_link_contacts(random_case(seed, fmt=fmt))
    return random_case(seed, variant, fmt=fmt)


def built(seed: int, model_name: str | None = None):
    """The case of ``seed``, whose Grasp must have been built (or raised a graspin error)."""
    c = case(seed, model_name)
    if c.error is not None:
        assert isinstance(c.error, GraspinError), f"seed {seed}: {c.error!r}"
        pytest.skip(f"seed {seed}: the grasp is refused: {c.error}")
    return c


def allowed_motions(stiffness) -> np.ndarray:
    """An orthonormal basis (6, 6 − r) of the motions that the rigid contacts allow."""
    R = stiffness.rigid
    if R.shape[1] == 0:
        return np.eye(6)
    return np.linalg.svd(np.eye(6) - R @ R.T)[0][:, : 6 - R.shape[1]]


# -- the generator itself ---------------------------------------------------------------------
def batch_of_one(grasp, c, **options):
    """``grasp`` (the case ``c``'s forces and wrench) as a batch of one through the fast path."""
    return batch_stiffness(
        grasp.hand,
        np.asarray(grasp.q)[None],
        list(grasp.contacts),
        np.array([x.point for x in grasp.contacts])[None],
        np.array([x.normal for x in grasp.contacts])[None],
        joint_stiffness=grasp.joint_stiffness,
        forces=c.forces[None],
        object_origins=grasp.object_origin[None],
        external_wrenches=None if c.external_wrench is None else c.external_wrench[None],
        **options,
    )


def test_the_hands_cover_the_ranges_asked_for():
    specs = [random_hand_spec(seed) for seed in SEEDS]
    assert {len(s.fingers) for s in specs} == set(range(FINGERS[0], FINGERS[1] + 1))
    assert {len(s.fingers[0].joints) for s in specs} == set(range(JOINTS[0], JOINTS[1] + 1))
    kinds = {j.kind for s in specs for j in s.joints}
    assert kinds == {"revolute", "prismatic"}
    assert {case(seed).model_name for seed in SEEDS} == set(MODEL_NAMES)


def test_the_contacts_lie_on_the_tip_spheres_with_the_objects_outward_normal():
    for seed in SEEDS[:5]:
        c = case(seed)
        centres = tip_centres(c.hand, c.q, c.spec.tips)
        for contact, centre in zip(c.contacts, centres, strict=True):
            r = c.spec.tip_radius(contact.link)
            # the tip centre is r along the outward normal: the finger presses along −n
            np.testing.assert_allclose(contact.point + r * contact.normal, centre, atol=1e-15)
            assert (contact.point - c.centre) @ contact.normal > 0


@pytest.mark.parametrize("seed", SEEDS)
def test_the_urdf_the_mjcf_and_the_pinocchio_model_give_the_same_grasp(seed):
    cases = [random_case(seed, fmt=fmt) for fmt in FORMATS]
    for c in cases:
        assert c.error is None or isinstance(c.error, GraspinError), (c, c.error)
    reference = cases[0]
    if reference.error is not None:
        assert all(type(c.error) is type(reference.error) for c in cases)
        return
    K = reference.grasp.stiffness(reference.forces, external_wrench=reference.external_wrench).K
    for c in cases[1:]:
        assert c.hand.joint_names == reference.hand.joint_names
        np.testing.assert_allclose(c.q, reference.q)
        np.testing.assert_allclose(c.grasp.J, reference.grasp.J, atol=1e-12)
        np.testing.assert_allclose(c.grasp.G, reference.grasp.G, atol=1e-12)
        K_c = c.grasp.stiffness(c.forces, external_wrench=c.external_wrench).K
        np.testing.assert_allclose(K_c, K, atol=1e-12 * np.abs(K).max())


# -- (a) the command line -----------------------------------------------------------------------
def run_cli(argv, capsys):
    """(status, stdout, other stderr lines): a traceback escaping main() fails the test itself.

    Warning lines are left out, except those that say an analysis failed.
    """
    status = main(argv)
    out, err = capsys.readouterr()
    lines = [
        line
        for line in err.splitlines()
        if not line.startswith("graspin: warning: ") or " failed: " in line
    ]
    return status, out, lines


@pytest.mark.parametrize("seed, model_name", WITH_EXTRA)
def test_graspin_stiffness_prints_K_or_one_clear_error(seed, model_name, tmp_path, capsys):
    """Text from the URDF's grasp file and JSON from the MJCF's (or the other way round)."""
    c = case(seed, model_name)
    (tmp_path / "hand.urdf").write_text(urdf_text(c.spec))
    (tmp_path / "hand.xml").write_text(mjcf_text(c.spec))
    files = []
    for hand_file in ("hand.urdf", "hand.xml"):
        files.append(tmp_path / f"grasp_{hand_file.replace('.', '_')}.toml")
        files[-1].write_text(grasp_toml(c, hand_file))
    text_file, json_file = files if seed % 2 == 0 else files[::-1]

    status, out, errors = run_cli(["stiffness", str(text_file)], capsys)
    assert status in (0, 2)
    if status == 2:
        assert out == ""
        assert len(errors) == 1 and errors[0].startswith("graspin: error: "), errors
    else:
        assert errors == []
        assert "grasp stiffness K" in out and "slip margins" in out

    # what the Python API computes, the command must print: one analysis that fails (a slip LP)
    # may be marked in the report but must not take K down with it
    from graspin.io.grasp_file import load_grasp_file

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the command prints them; not judged here
            K_api = load_grasp_file(text_file).stiffness().K
    except GraspinError:
        K_api = None
    if K_api is not None:
        assert status == 0, f"seed {seed}: K exists but the command said {errors}"

    status_json, out_json, errors_json = run_cli(["stiffness", "--json", str(json_file)], capsys)
    assert status_json == status
    if status == 0:
        report = json.loads(out_json)
        K = np.array(report["K"])
        assert K.shape == (6, 6) and np.all(np.isfinite(K))
        if K_api is not None:  # the other format's file: the same hand, the same K
            np.testing.assert_allclose(K, K_api, atol=1e-9 * np.abs(K_api).max())
        assert len(report["slip_margins"]) == len(SLIP_DIRECTIONS)
        # these grasps are consistent and their LPs solvable (HiGHS, below): no analysis fails
        assert report["errors"] == [], report["errors"]
    else:
        assert len(errors_json) == 1 and errors_json[0].startswith("graspin: error: ")


@pytest.mark.parametrize("seed", SEEDS[:10])
def test_forces_no_hand_can_hold_are_one_error_line_naming_the_file(seed, tmp_path, capsys):
    """100 N per tip: most random hands exceed their effort limits; HiGHS says which."""
    c = built(seed)
    (tmp_path / "hand.urdf").write_text(urdf_text(c.spec))
    path = tmp_path / "grasp.toml"
    path.write_text(grasp_toml(c, "hand.urdf", min_normal=100.0))
    problem = build_internal_force_qp(
        c.grasp, WEIGHT, limits=ForceLimits(min_normal=100.0, torque_limits="urdf")
    )
    status, out, errors = run_cli(["stiffness", str(path)], capsys)
    if feasible_by_highs(problem):
        assert status == 0 and errors == [], errors
        return
    assert status == 2 and out == ""
    assert len(errors) == 1, errors
    assert errors[0].startswith(f"graspin: error: {path}: forces: infeasible: ")
    assert "torque limits" in errors[0]


# -- (b) stiffness against the nonlinear solver ---------------------------------------------------
@pytest.mark.parametrize("seed, model_name", WITH_EXTRA + LINKS)
def test_stiffness_with_squeezing_forces_matches_the_solver(seed, model_name):
    c = built(seed, model_name)
    grasp, forces, external = c.grasp, c.forces, c.external_wrench
    try:
        stiffness = grasp.stiffness(forces, external_wrench=external)
        K = stiffness.K
    except SingularGraspError:
        # a finger that buckles under its load: no stiffness exists, and graspin says so
        return
    assert np.all(np.isfinite(K))
    np.testing.assert_allclose(K, stiffness.K_structural + stiffness.K_geometric)
    D = allowed_motions(stiffness)
    if D.shape[1] == 0:
        # the rigid contacts block every motion (over-determined fingers): nothing to compare
        np.testing.assert_array_equal(K, 0.0)
        return
    solver = QuasiStaticSolver(grasp, forces, external_wrench=external)
    errors = []
    for step in (FD_STEP, FD_STEP / 10, FD_STEP / 100):
        try:
            fd = solver.wrench_jacobian(D, step=step * grasp.link_size)
        except ConvergenceError:
            # over-determined rigid contacts allow D to first order only: a finite step along
            # it violates them at second order, beyond Newton's tolerance (seed 268, two
            # contacts per finger); a smaller step meets it
            errors.append(None)
            continue
        # compared on the allowed motions: along the rigid ones the reaction of over-determined
        # rigid contacts is statically indeterminate, and K is zero there by definition
        errors.append(np.abs(D.T @ (fd - K @ D)).max() / np.abs(K).max())
        if errors[-1] < TOL:
            break
    # A stiff, strongly curved grasp (stiffnesses over 6 decades, rolling tips: seeds 159, 215)
    # needs a smaller step; then the difference must be truncation, falling as h² (100× per
    # decade; 30× allowed), not an error of K.
    label = f"seed {seed} ({c.spec.name}, {c.model_name}): |K_fd − K| {errors}"
    assert errors[-1] is not None and errors[-1] < TOL, label
    measured = [e for e in errors if e is not None]
    assert all(a > 30 * b for a, b in zip(measured, measured[1:])), label


COMPLIANT = [(s, None) for s in SEEDS if "compliant" in MODEL_NAMES[s % len(MODEL_NAMES)]]


@pytest.mark.parametrize("seed, model_name", COMPLIANT + EXTRA)
def test_structural_stiffness_is_the_classical_formula_for_compliant_contacts(seed, model_name):
    c = built(seed, model_name)
    grasp = c.grasp
    assert not grasp.rigid_components.any()
    inner = grasp.compliance + grasp.J @ np.linalg.solve(grasp.joint_stiffness, grasp.J.T)
    expected = grasp.G @ np.linalg.solve(inner, grasp.G.T)
    atol = 1e-9 * np.abs(expected).max()
    np.testing.assert_allclose(grasp.stiffness().K, expected, atol=atol)
    try:
        stiffness = grasp.stiffness(c.forces, external_wrench=c.external_wrench)
    except SingularGraspError:
        return
    np.testing.assert_allclose(stiffness.K_structural, expected, atol=atol)


# -- (c) the internal-force QP against quadprog and HiGHS -----------------------------------------
def highs(cost, *, first: str = "highs-ds", **problem):
    """The result of linprog by HiGHS: ``first``, then the other method if that decides nothing.

    On a nearly infeasible problem (1 % beyond a torque limit, random seed 82) the dual simplex
    was seen to end with model status "Unknown"; the interior-point method then proves it
    infeasible. One of the two must say solved or infeasible.
    """
    methods = [first] + [m for m in ("highs-ds", "highs-ipm") if m != first]
    for method in methods:
        result = linprog(cost, method=method, **problem)
        if result.status in (0, 2):  # solved or infeasible
            return result
    raise AssertionError(f"HiGHS decides nothing: {result.message}")


def feasible_by_highs(problem) -> bool:
    """Whether A f = b, l ≤ C f ≤ u has a solution (HiGHS, zero objective)."""
    A_ub, b_ub = _finite_rows(problem)
    result = highs(
        np.zeros(problem.A.shape[1]), A_ub=A_ub, b_ub=b_ub, A_eq=problem.A, b_eq=problem.b,
        bounds=(None, None),
    )  # fmt: skip
    return result.status == 0


def _finite_rows(problem):
    """C f ≤ u and −C f ≤ −l as one A_ub f ≤ b_ub, without the rows of infinite bounds."""
    upper = problem.u < INFINITY
    lower = problem.l > -INFINITY
    A_ub = np.vstack([problem.C[upper], -problem.C[lower]])
    b_ub = np.concatenate([problem.u[upper], -problem.l[lower]])
    return A_ub, b_ub


def quadprog_optimum(problem):
    """(f, objective) of the QP by quadprog, or None when quadprog finds it inconsistent."""
    A_ub, b_ub = _finite_rows(problem)
    M = np.vstack([problem.A, -A_ub]).T  # quadprog: Mᵗx ≥ c, the first meq rows equalities
    rhs = np.concatenate([problem.b, -b_ub])
    H, a = np.array(problem.H), -np.array(problem.g)  # quadprog refuses read-only arrays
    try:
        f = quadprog.solve_qp(H, a, M, rhs, meq=problem.A.shape[0])[0]
    except ValueError as exc:
        if "inconsistent" not in str(exc):
            raise
        return None
    return f, float(0.5 * f @ problem.H @ f + problem.g @ f)


def violation(problem, f) -> float:
    """Worst violation of A f = b and l ≤ C f ≤ u [N]."""
    Cf = problem.C @ f
    return float(
        max(
            np.abs(problem.A @ f - problem.b).max(initial=0.0),
            np.max(problem.l - Cf, initial=0.0),
            np.max(Cf - problem.u, initial=0.0),
        )
    )


def lp_optimum_by_highs(problem) -> float:
    """The optimum of the LP min gᵗf (objective "sum_normal") by HiGHS's dual simplex."""
    A_ub, b_ub = _finite_rows(problem)
    result = highs(
        problem.g, A_ub=A_ub, b_ub=b_ub, A_eq=problem.A, b_eq=problem.b, bounds=(None, None)
    )
    assert result.status == 0, result.message
    return float(result.fun)


#: (objective, min_normal [N]): at 30 N some grasps exceed their joints' effort limits.
QP_SETTINGS = [("min_squeeze", MIN_NORMAL), ("min_squeeze", 30.0), ("sum_normal", MIN_NORMAL)]


@pytest.mark.parametrize("objective, min_normal", QP_SETTINGS)
@pytest.mark.parametrize("seed, variant", [(seed, None) for seed in SEEDS] + LINKS)
def test_the_internal_force_qp_agrees_with_quadprog_and_highs(seed, variant, objective, min_normal):
    grasp = built(seed, variant).grasp
    options = dict(
        limits=ForceLimits(min_normal=min_normal, torque_limits="urdf"), objective=objective
    )
    problem = build_internal_force_qp(grasp, WEIGHT, **options)
    feasible = feasible_by_highs(problem)
    try:
        selection = select_internal_forces(grasp, WEIGHT, **options)
    except InfeasibleError:
        assert not feasible, f"seed {seed}: graspin says infeasible, HiGHS finds a solution"
        if objective == "min_squeeze":
            assert quadprog_optimum(problem) is None
        return
    assert feasible, f"seed {seed}: graspin returned forces for a problem HiGHS proves infeasible"
    assert violation(problem, selection.forces) <= 1e-8 * problem.scale
    if objective == "sum_normal":
        # an LP: its optimum value is unique, its place need not be
        optimum = lp_optimum_by_highs(problem)
        assert selection.objective == pytest.approx(optimum, rel=1e-6, abs=1e-9)
        return
    reference = quadprog_optimum(problem)
    assert reference is not None, f"seed {seed}: quadprog calls a feasible problem inconsistent"
    f_ref, objective_ref = reference
    assert violation(problem, f_ref) <= 1e-8 * problem.scale
    # the same strictly convex problem: the same optimum, in value and in place
    assert selection.objective == pytest.approx(objective_ref, rel=1e-6, abs=1e-9)
    np.testing.assert_allclose(selection.forces, f_ref, atol=1e-5 * np.abs(f_ref).max())


# -- (d) the re-optimising slip LPs against HiGHS -------------------------------------------------
def slip_lp_by_highs(problem, d, method: str) -> float | None:
    """Max s s.t. G f + W₀ + s d = 0, l ≤ C f ≤ u, 0 ≤ s ≤ MAX_LOAD, by HiGHS; None: infeasible.

    Written from the internal-force problem's rows (the limits of active_slip), with the full
    six equilibrium rows: HiGHS copes with the dependent ones.
    """
    nc = problem.G.shape[1]
    A_ub, b_ub = _finite_rows(problem)
    A_ub = np.hstack([A_ub, np.zeros((A_ub.shape[0], 1))])
    A_eq = np.hstack([problem.G, d[:, None]])
    cost = np.zeros(nc + 1)
    cost[-1] = -1.0
    result = highs(
        cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=-problem.external_wrench,
        bounds=[(None, None)] * nc + [(0.0, MAX_LOAD)], first=method,
    )  # fmt: skip
    return float(result.x[-1]) if result.status == 0 else None


def load_of(s: float) -> float:
    return np.inf if s >= MAX_LOAD * (1 - 1e-9) else s


def outside_range_of_G(G, d) -> bool:
    """Whether the wrench d has a part that no contact force balances (outside G's range)."""
    U, sv, _ = np.linalg.svd(G)
    rank = int(np.sum(sv > 1e-10 * sv.max()))
    return bool(np.linalg.norm(U[:, rank:].T @ d) > 1e-9 * np.linalg.norm(d))


@pytest.mark.parametrize("seed", SEEDS)
def test_every_slip_lp_agrees_with_highs(seed):
    grasp = built(seed).grasp
    options = dict(limits=ForceLimits(min_normal=MIN_NORMAL, torque_limits="urdf"))
    problem = build_internal_force_qp(grasp, WEIGHT, **options)
    if not feasible_by_highs(problem):
        # W₀ itself cannot be held (a load may still make room: that is not a margin)
        for _, d in SLIP_DIRECTIONS:
            with pytest.raises(InfeasibleError):
                active_slip(grasp, np.array(d, dtype=float), external_wrench=WEIGHT, **options)
        return
    disagreements = []
    for label, d in SLIP_DIRECTIONS:
        d = np.array(d, dtype=float)
        by_ds = slip_lp_by_highs(problem, d, "highs-ds")
        by_ipm = slip_lp_by_highs(problem, d, "highs-ipm")
        # the two HiGHS methods agree with each other: the reference is sound
        assert (by_ds is None) == (by_ipm is None), label
        if by_ds is not None:
            assert load_of(by_ipm) == pytest.approx(load_of(by_ds), rel=1e-6, abs=1e-6)
        unresisted = outside_range_of_G(grasp.G, d)
        if unresisted and by_ds is not None:
            assert by_ds == pytest.approx(0.0, abs=1e-9), label  # nothing balances d: s = 0
        try:
            result = active_slip(grasp, d, external_wrench=WEIGHT, **options)
        except InfeasibleError as exc:
            if by_ds is not None:
                disagreements.append(f"{label}: graspin {exc}; HiGHS s = {by_ds:.6g}")
            continue
        except SingularGraspError as exc:
            # "not resisted" is right when d has a part no contact force can balance
            if not unresisted or by_ds is None:
                disagreements.append(f"{label}: graspin {exc}; HiGHS s = {by_ds}")
            continue
        except GraspinError as exc:  # e.g. ConvergenceError on a problem HiGHS solves
            disagreements.append(f"{label}: graspin {type(exc).__name__}: {exc}; HiGHS {by_ds}")
            continue
        if by_ds is None:
            disagreements.append(f"{label}: graspin s = {result.load:.6g}; HiGHS infeasible")
        elif result.load != pytest.approx(load_of(by_ds), rel=1e-6, abs=1e-6):
            disagreements.append(f"{label}: graspin s = {result.load:.6g}, HiGHS {by_ds:.6g}")
    assert not disagreements, f"seed {seed}: " + "; ".join(disagreements)


@pytest.mark.parametrize("seed", SEEDS)
def test_a_slip_lp_whose_load_cannot_be_held_at_all_is_infeasible(seed):
    """At 30 N per tip some hands exceed their effort limits before any load is added.

    HiGHS proves W₀ infeasible; a larger load may still be holdable (an external force can
    take up the pressing forces that the torque limits forbid: seeds 148, 201), but a margin
    starts from a held load, so graspin says infeasible.
    """
    grasp = built(seed).grasp
    options = dict(limits=ForceLimits(min_normal=30.0, torque_limits="urdf"))
    problem = build_internal_force_qp(grasp, WEIGHT, **options)
    d = np.array(SLIP_DIRECTIONS[5][1], dtype=float)  # force -z: the weight's direction
    if feasible_by_highs(problem):
        return  # (the feasible ones are the test above's business)
    with pytest.raises(InfeasibleError):
        active_slip(grasp, d, external_wrench=WEIGHT, **options)


# -- the grasps graspin refuses ---------------------------------------------------------------
def test_every_refused_grasp_is_a_graspin_error_and_most_are_not_refused():
    outcomes = {}
    for seed in SEEDS:
        c = case(seed)
        try:
            if c.error is not None:
                raise c.error
            c.grasp.stiffness(c.forces, external_wrench=c.external_wrench)
            select_internal_forces(
                c.grasp, WEIGHT, limits=ForceLimits(min_normal=MIN_NORMAL, torque_limits="urdf")
            )
        except GraspinError as exc:
            outcomes[seed] = type(exc).__name__
        else:
            outcomes[seed] = "ok"
    refused = {seed: kind for seed, kind in outcomes.items() if kind != "ok"}
    # a random hand is not a hard case by design: most grasps hold
    assert len(refused) <= N_HANDS // 3, refused


# -- stability at the critical load -----------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_at_the_critical_load_the_stiffness_turns_indefinite_and_the_verdict_flips(seed):
    """Scaling a squeeze by critical_load makes sym(K) singular on the resisted motions.

    That is where is_stable's test (sym(K) positive definite) first fails: the verdict turns
    from stable just below it to unstable just above. Where K is symmetric, K itself is
    singular there and its compliance does not exist (a graspin error, not a huge number);
    rolling contacts make K non-symmetric (Montana's equations), and sym(K) may then turn
    indefinite before K turns singular.
    """
    c = built(seed)
    if c.external_wrench is not None:
        return  # the critical load scales the contact forces of a squeeze
    grasp, forces = c.grasp, c.forces
    try:
        stiffness = grasp.stiffness(forces)
    except SingularGraspError:
        return
    alpha = stiffness.critical_load
    if not np.isfinite(alpha) or not stiffness.is_stable:
        return
    try:
        at = grasp.stiffness(alpha * forces)
    except SingularGraspError:
        return  # a finger buckles there: no K at all, and graspin says so
    # zero to about the band of the stability analysis (1e-9 of the stiffness; the
    # non-symmetric case is found by iteration and stops on entering the band)
    scale = np.abs(at.K_structural).max()
    assert abs(at.eigenvalues[0]) <= 1e-8 * scale, at.eigenvalues
    if np.abs(at.K - at.K.T).max() <= 1e-12 * scale:
        with pytest.raises(SingularGraspError):
            at.compliance  # noqa: B018 - the property raises
    # just either side the verdict flips, unless the smallest eigenvalue is still inside the
    # band that the stability analysis counts as zero (a soft mode against stiff ones)
    for factor, stable in ((1 - 1e-3, True), (1 + 1e-3, False)):
        near = grasp.stiffness(factor * alpha * forces)
        eigenvalues = near.eigenvalues
        if abs(eigenvalues[0]) > 1e-8 * np.abs(eigenvalues).max():
            assert near.is_stable == stable, (factor, eigenvalues[0])


# -- contacts found on an object that every tip touches -------------------------------------
@functools.cache
def touching_case(seed: int):
    try:
        return random_case(seed, fmt=FORMATS[seed % len(FORMATS)], touching=True)
    except RuntimeError as exc:  # the generator found no touching configuration
        pytest.skip(str(exc))


@pytest.mark.parametrize("seed", SEEDS)
def test_find_contacts_finds_where_the_tip_spheres_touch_the_object(seed):
    c = touching_case(seed)
    model = c.contacts[0].model
    found = find_contacts(c.hand, c.q, c.object, model=model, tips=list(c.spec.tips))
    assert [f.contact.link for f in found] == list(c.spec.tips)
    for f, expected in zip(found, c.contacts, strict=True):
        r = c.spec.tip_radius(expected.link)
        assert abs(f.gap) < 1e-9
        np.testing.assert_allclose(f.contact.point, expected.point, atol=1e-9)
        np.testing.assert_allclose(f.contact.normal, expected.normal, atol=1e-9)
        k_object, k_finger = 1 / c.object_radius, 1 / r  # [1/m]
        np.testing.assert_allclose(f.object_curvature, k_object * np.eye(2), atol=1e-9 * k_object)
        np.testing.assert_allclose(f.finger_curvature, k_finger * np.eye(2), atol=1e-9 * k_finger)


@pytest.mark.parametrize("seed", SEEDS)
def test_graspin_stiffness_on_an_object_file_equals_the_listed_contacts(seed, tmp_path, capsys):
    """[object] (contacts found) and [[contacts]] (listed) files of one grasp give one K."""
    c = touching_case(seed)
    hand_file = "hand.xml" if seed % 2 else "hand.urdf"
    (tmp_path / hand_file).write_text(mjcf_text(c.spec) if seed % 2 else urdf_text(c.spec))
    found_file, listed_file = tmp_path / "found.toml", tmp_path / "listed.toml"
    found_file.write_text(grasp_toml(c, hand_file, found=True))
    listed_file.write_text(grasp_toml(c, hand_file))
    status, out, errors = run_cli(["stiffness", "--json", str(found_file)], capsys)
    from graspin.io.grasp_file import load_grasp_file

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the command prints them; not judged here
            listed = load_grasp_file(listed_file)
            K_listed = listed.stiffness().K
    except GraspinError as exc:
        # the same grasp refused the same way: one line, the same error class's message start
        assert status == 2 and len(errors) == 1, (exc, errors)
        return
    assert status == 0 and errors == [], errors
    report = json.loads(out)
    assert report["object"]["shape"] == "Sphere"
    np.testing.assert_allclose(report["object_origin"], listed.grasp.object_origin, atol=1e-15)
    K = np.array(report["K"])
    np.testing.assert_allclose(K, K_listed, atol=1e-7 * np.abs(K_listed).max())


# -- the batch path -----------------------------------------------------------------------------
@pytest.mark.parametrize("seed, variant", [(seed, None) for seed in SEEDS] + LINKS)
def test_batch_stiffness_equals_the_grasps_own(seed, variant):
    """The compiled batch kernel (or its exact fallback) on one grasp equals Grasp.stiffness."""
    c = built(seed, variant)
    grasp = c.grasp
    try:
        expected = grasp.stiffness(c.forces, external_wrench=c.external_wrench)
    except SingularGraspError:
        return
    batch = batch_of_one(grasp, c, critical_load=True)
    scale = np.abs(expected.K).max()
    np.testing.assert_allclose(batch.K[0], expected.K, atol=1e-9 * scale)
    np.testing.assert_allclose(batch.K_structural[0], expected.K_structural, atol=1e-9 * scale)
    m = expected.modes.shape[1]
    np.testing.assert_allclose(batch.eigenvalues[0, :m], expected.eigenvalues, atol=1e-9 * scale)
    assert np.all(np.isnan(batch.eigenvalues[0, m:]))
    assert batch.n_rigid[0] == expected.rigid.shape[1]
    assert batch.n_free[0] in (expected.free.shape[1], -1)  # -1: not analysed (rolling)
    assert batch.is_stable[0] == expected.is_stable
    assert batch.critical_load[0] == pytest.approx(expected.critical_load, rel=1e-9)


# -- covariance and the passive response ----------------------------------------------------------
def _skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@pytest.mark.parametrize("seed", SEEDS)
def test_moving_the_object_origin_transforms_K_by_the_adjoint_congruence(seed):
    """K about O + r is T⁻ᵗ K T⁻¹ at zero external load (frame covariance).

    A twist about O, [δp; δθ], is [δp + δθ × r; δθ] about O + r: δx' = T δx with
    T = [[I, −[r]×], [0, I]]; the wrench about O + r is [F; M − r × F] = T⁻ᵗ W.
    """
    c = built(seed)
    if c.external_wrench is not None:
        return  # covariance holds at zero external load
    grasp = c.grasp
    try:
        K = grasp.stiffness(c.forces)
    except SingularGraspError:
        return
    if K.rigid.shape[1]:
        return  # with rigid directions only the allowed block transforms (GraspStiffness)
    r = 0.03 * np.random.default_rng([41, seed]).normal(size=3)
    moved = Grasp(
        c.hand, c.q, c.contacts, joint_stiffness=c.joint_stiffness,
        object_origin=grasp.object_origin + r,
    )  # fmt: skip
    T = np.eye(6)
    T[:3, 3:] = -_skew(r)
    T_inv = np.linalg.inv(T)
    expected = T_inv.T @ K.K @ T_inv
    np.testing.assert_allclose(
        moved.stiffness(c.forces).K, expected, atol=1e-9 * np.abs(expected).max()
    )


@pytest.mark.parametrize("seed", SEEDS)
def test_the_passive_slip_load_puts_one_contact_on_its_limit(seed):
    """passive_slip's load along each CLI direction: at it the first contact reaches a limit.

    The forces λ₀ + s δλ keep every contact inside its exact cone (α ≤ 1) and the contact it
    names on it (α = 1 for slip, f_n = 0 for separation); its displacement solves K δx = s d
    where K resists every motion.
    """
    c = built(seed)
    grasp, forces, external = c.grasp, c.forces, c.external_wrench
    try:
        K = grasp.stiffness(forces, external_wrench=external)
    except SingularGraspError:
        return
    every_motion_resisted = K.rigid.shape[1] == 0 and K.free.shape[1] == 0
    for label, d in SLIP_DIRECTIONS:
        d = np.array(d, dtype=float)
        try:
            result = passive_slip(grasp, forces, d, external_wrench=external)
        except SingularGraspError:
            # not resisted: no contact force, or no stiffness, along d
            assert outside_range_of_G(grasp.G, d) or K.free.shape[1], label
            continue
        if not np.isfinite(result.load):
            continue
        assert result.load >= 0
        if every_motion_resisted:  # the hand's restoring wrench balances the load
            x = result.displacement  # rounding: relative to |K| |δx| (|K| up to 2.5e7, seed 313)
            atol = 1e-9 * (np.abs(K.K).max() * np.abs(x).max() + result.load)
            np.testing.assert_allclose(K.K @ x, result.load * d, atol=atol)
        assert np.max(result.alpha) <= 1 + 1e-6, (label, result.alpha)
        i = result.contact
        if result.event == "slip":
            assert result.alpha[i] == pytest.approx(1.0, abs=1e-6), (label, result.alpha)
        elif result.event == "separation":
            s = grasp.slices[i]
            f_n = -result.forces[s][grasp.contacts[i].model.indices.index(2)]
            assert f_n == pytest.approx(0.0, abs=1e-9 * np.abs(forces).max()), label


# -- graspin hand -------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS[:10])
def test_graspin_hand_lists_the_generated_fingers_and_joints(seed, tmp_path, capsys):
    import re

    spec = random_hand_spec(seed)
    for name, text in (("hand.urdf", urdf_text(spec)), ("hand.xml", mjcf_text(spec))):
        (tmp_path / name).write_text(text)
        status, out, errors = run_cli(["hand", str(tmp_path / name)], capsys)
        assert status == 0 and errors == [], errors
        for finger in spec.fingers:
            joints = ", ".join(j.name for j in finger.joints)
            assert f"tip {finger.tip}, joints {joints}" in out
        listed = {
            m[1]: (m[2], np.array(m[3].split(), dtype=float))
            for m in re.finditer(r"^\s+(\S+)\s+(revolute|prismatic)\s+\[([^\]]+)\]", out, re.M)
        }
        for j in spec.joints:
            kind, axis = listed[j.name]
            assert kind == j.kind
            np.testing.assert_allclose(axis, j.axis, atol=1e-5)  # printed with 6 digits


@pytest.mark.parametrize("seed", SEEDS)
def test_an_evaluator_with_attached_contacts_follows_the_links(seed):
    """StiffnessEvaluator.from_grasp at nearby configurations equals Grasps built there.

    The contacts ride on their links: at q' a contact's frame is the link's motion from q to q'
    applied to its frame at q; the structural K of the Grasp with those contacts is the
    reference (the forces of q would not balance at q').
    """
    c = built(seed)
    grasp, hand = c.grasp, c.hand
    rng = np.random.default_rng([43, seed])
    qs = c.q + 0.05 * rng.normal(size=(4, hand.nq))
    qs = np.clip(qs, hand.model.lowerPositionLimit, hand.model.upperPositionLimit)
    with warnings.catch_warnings():
        # riding on fingers that moved, a normal may turn toward the others: not judged
        warnings.filterwarnings("ignore", ".*contact normals point(ing)? toward", GraspinWarning)
        batch = StiffnessEvaluator.from_grasp(grasp).batch(qs)
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, c.q)
    at_q = [pin.SE3(data.oMf[hand.link_frame_id(x.link)]) for x in grasp.contacts]  # copies
    for n, q in enumerate(qs):
        pin.framesForwardKinematics(hand.model, data, q)
        moved = []
        for x, before in zip(grasp.contacts, at_q, strict=True):
            motion = data.oMf[hand.link_frame_id(x.link)] * before.inverse()
            R = motion.rotation @ x.rotation
            moved.append(Contact(x.link, motion.act(x.point), R[:, 2], x.model, tangent=R[:, 0]))
        with warnings.catch_warnings():
            # riding on fingers that moved, a normal may turn toward the others: not judged
            warnings.filterwarnings("ignore", "contact normals point toward", GraspinWarning)
            reference = Grasp(
                hand, q, moved, joint_stiffness=grasp.joint_stiffness,
                object_origin=grasp.object_origin,
            ).stiffness()  # fmt: skip
        scale = np.abs(reference.K).max()
        np.testing.assert_allclose(batch.K[n], reference.K, atol=1e-9 * scale)
        assert batch.n_rigid[n] == reference.rigid.shape[1]


# -- continuous joints (nq ≠ nv) ----------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS[:10])
def test_continuous_joints_give_the_grasp_of_the_limited_ones(seed, tmp_path, capsys):
    """Every revolute joint continuous: q holds (cos θ, sin θ) per joint, nq > nv.

    The same kinematics, so the same K; the solver (pin.integrate on q) and the batch kernel
    agree with it, and a grasp file gives q as nq numbers.
    """
    c = built(seed)
    text = continuous_urdf_text(c.spec)
    hand = Hand.from_xml(text)
    q = continuous_configuration(hand, c.joints)
    assert hand.nq > hand.nv == c.hand.nv
    grasp = Grasp(
        hand, q, c.contacts, joint_stiffness=c.joint_stiffness, object_origin=c.centre
    )  # fmt: skip
    try:
        expected = c.grasp.stiffness(c.forces, external_wrench=c.external_wrench)
    except SingularGraspError:
        return
    stiffness = grasp.stiffness(c.forces, external_wrench=c.external_wrench)
    scale = np.abs(expected.K).max()
    np.testing.assert_allclose(stiffness.K, expected.K, atol=1e-12 * scale)
    D = allowed_motions(stiffness)
    if D.shape[1]:
        solver = QuasiStaticSolver(grasp, c.forces, external_wrench=c.external_wrench)
        fd = solver.wrench_jacobian(D, step=FD_STEP * grasp.link_size)
        assert np.abs(D.T @ (fd - stiffness.K @ D)).max() / scale < TOL
    batch = batch_of_one(grasp, c)
    np.testing.assert_allclose(batch.K[0], expected.K, atol=1e-9 * scale)

    (tmp_path / "hand.urdf").write_text(text)
    path = tmp_path / "grasp.toml"
    path.write_text(grasp_toml(c, "hand.urdf", forces="values", q=q))
    status, out, errors = run_cli(["stiffness", "--json", str(path)], capsys)
    assert status == 0 and errors == [], errors
    np.testing.assert_allclose(np.array(json.loads(out)["K"]), expected.K, atol=1e-9 * scale)


# -- graspin batch ------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS[:6])
def test_graspin_batch_on_a_random_hand_gives_the_grasps_K(seed, tmp_path, capsys):
    """A .npz of three configurations (q, the forces, the external wrench) of the grasp."""
    c = built(seed)
    try:
        expected = c.grasp.stiffness(c.forces, external_wrench=c.external_wrench)
    except SingularGraspError:
        return
    hand_file = "hand.xml" if seed % 2 else "hand.urdf"
    (tmp_path / hand_file).write_text(mjcf_text(c.spec) if seed % 2 else urdf_text(c.spec))
    grasp_file = tmp_path / "grasp.toml"
    grasp_file.write_text(grasp_toml(c, hand_file, forces="none"))
    wrench = np.zeros(6) if c.external_wrench is None else c.external_wrench
    configs = tmp_path / "configs.npz"
    np.savez(
        configs,
        q=np.repeat(c.q[None], 3, axis=0),
        forces=np.repeat(c.forces[None], 3, axis=0),
        external_wrenches=np.repeat(wrench[None], 3, axis=0),
    )
    output = tmp_path / "out.npz"
    argv = ["batch", str(grasp_file), str(configs), "-o", str(output), "--no-progress"]
    status, out, errors = run_cli(argv, capsys)
    assert status == 0 and errors == [], errors
    with np.load(output) as result:
        scale = np.abs(expected.K).max()
        for K in result["K"]:
            np.testing.assert_allclose(K, expected.K, atol=1e-9 * scale)
        assert list(result["n_rigid"]) == [expected.rigid.shape[1]] * 3
