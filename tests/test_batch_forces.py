"""Batched internal forces (graspin.fast.forces) against select_internal_forces, grasp by grasp.

The reference is the single-grasp path: :func:`graspin.select_internal_forces` on the
:class:`graspin.Grasp` of each configuration (its contacts placed here, independently of the
evaluator), and ``Grasp.stiffness`` at the forces. Both paths solve the same strictly convex QP
with DAQP (the optimum is unique; the batch's QPs are assembled independently, with array
operations), so the forces agree to rounding of the two assemblies: FORCE_TOL relative to the
largest force; K to 1e-12 relative as in
tests/test_batch.py. Infeasible configurations must be exactly those where the reference raises
InfeasibleError.
"""

import dataclasses
import re
import warnings

import numpy as np
import pinocchio as pin
import pytest
from random_hands import random_case

from graspin.contacts.contact import Contact
from graspin.contacts.friction import PlanarLimits
from graspin.contacts.models import PointContact, RollingContact, SoftFinger
from graspin.exceptions import (
    ConvergenceError,
    GraspinWarning,
    InfeasibleError,
    InvalidInputError,
)
from graspin.fast import forces as batch_forces
from graspin.fast.evaluator import StiffnessEvaluator, batch_stiffness
from graspin.fast.forces import (
    FORCE_STATUS,
    build_batch_force_qp,
    contact_geometry,
    frames_from_normals,
    solve_batch_force_qp,
)
from graspin.forces.limits import ForceLimits
from graspin.forces.selection import build_internal_force_qp, select_internal_forces
from graspin.grasp import Grasp
from graspin.io.batch_file import run_batch_file
from graspin.io.grasp_file import default_grasp_path, load_grasp_file

#: Both paths solve one strictly convex QP (weights >= 1/L² with L <= 0.2 m here) by an active
#: set, exactly: their optima agree far below this (1e-13 is typical).
FORCE_TOL = 1e-8
K_RTOL = 1e-12


def riding(grasp, q):
    """``grasp``'s contacts carried by their links to configuration q (the same local frames)."""
    hand = grasp.hand
    model, data = hand.model, hand.model.createData()
    joints = [model.frames[hand.link_frame_id(c.link)].parentJoint for c in grasp.contacts]
    pin.forwardKinematics(model, data, grasp.q)
    local = [
        data.oMi[j].actInv(pin.SE3(c.rotation, c.point)) for j, c in zip(joints, grasp.contacts)
    ]
    pin.forwardKinematics(model, data, q)
    placed = [data.oMi[j] * M for j, M in zip(joints, local)]
    return [
        Contact(c.link, M.translation, M.rotation[:, 2], c.model, tangent=M.rotation[:, 0])
        for c, M in zip(grasp.contacts, placed)
    ]


def reference(grasp, qs, limits, wrenches=None, contacts=None, origin=True):
    """Per configuration: (Grasp, InternalForces, or the InfeasibleError or ConvergenceError).

    The contacts ride on the links (or are ``contacts[g]``); O is ``grasp.object_origin`` (or
    the centroid of the contacts where ``origin`` is False).
    """
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraspinWarning)
        for g, q in enumerate(qs):
            single = Grasp(
                grasp.hand,
                q,
                riding(grasp, q) if contacts is None else contacts[g],
                joint_stiffness=grasp.joint_stiffness,
                object_origin=grasp.object_origin if origin else None,
            )
            w = None if wrenches is None else wrenches[g]
            try:
                out.append((single, select_internal_forces(single, w, limits=limits)))
            except (InfeasibleError, ConvergenceError) as exc:
                out.append((single, exc))
    return out


def check(result, refs, wrenches=None):
    """Forces, status and K of a batch against the single-grasp references."""
    for g, (single, ref) in enumerate(refs):
        if isinstance(ref, InfeasibleError | ConvergenceError):
            expected = "infeasible" if isinstance(ref, InfeasibleError) else "not_converged"
            assert FORCE_STATUS[result.force_status[g]] == expected, g
            assert np.isnan(result.forces[g]).all() and np.isnan(result.K[g]).all()
            assert np.isnan(result.eigenvalues[g]).all() and result.n_free[g] == -1
            assert not result.is_stable[g]
            continue
        assert FORCE_STATUS[result.force_status[g]] == "ok", g
        scale = np.abs(ref.forces).max()
        np.testing.assert_allclose(result.forces[g], ref.forces, rtol=0, atol=FORCE_TOL * scale)
        w = None if wrenches is None else wrenches[g]
        K = single.stiffness(result.forces[g], external_wrench=w).K
        np.testing.assert_allclose(result.K[g], K, rtol=0, atol=K_RTOL * np.abs(K).max())
        Ks = single.stiffness().K
        np.testing.assert_allclose(
            result.K_structural[g], Ks, rtol=0, atol=K_RTOL * np.abs(Ks).max()
        )


def near(grasp, n, seed, spread):
    rng = np.random.default_rng(seed)
    return grasp.q + spread * rng.uniform(-1.0, 1.0, (n, grasp.hand.nq))


def two_finger_grasp(two_finger):
    w = 0.05
    model = PointContact(0.5, stiffness=1e3)
    contacts = [
        Contact("left_tip", [-w / 2, 0, 0], [-1.0, 0, 0], model),
        Contact("right_tip", [w / 2, 0, 0], [1.0, 0, 0], model),
    ]
    return Grasp(two_finger, two_finger.neutral(), contacts, joint_stiffness=[100, 100, 1] * 2)


def trifinger_grasp(trifinger, model):
    q = np.tile([0.2, 0.6, -1.3], 3)
    data = trifinger.model.createData()
    pin.framesForwardKinematics(trifinger.model, data, q)
    points = np.array(
        [data.oMf[trifinger.link_frame_id(f.tip)].translation for f in trifinger.fingers]
    )
    centre = np.array([0.0, 0.0, points[0, 2]])
    contacts = [Contact(f.tip, p, p - centre, model) for f, p in zip(trifinger.fingers, points)]
    return Grasp(trifinger, q, contacts, joint_stiffness=0.5, object_origin=centre)


# -- the QP matrices ---------------------------------------------------------------------------
def batch_qp_of(grasp, limits, wrench):
    ev = StiffnessEvaluator.from_grasp(grasp)
    Jw = pin.computeJointJacobians(grasp.hand.model, grasp.hand.model.createData(), grasp.q)
    points = np.array([c.point for c in grasp.contacts])[None]
    frames = np.array([c.rotation for c in grasp.contacts])[None]
    G, J, L = contact_geometry(
        grasp.hand,
        grasp.contacts,
        ev._layout["chains"],
        Jw[None].copy(),
        points,
        frames,
        np.array(grasp.object_origin)[None],
    )
    np.testing.assert_allclose(G[0], grasp.G, rtol=0, atol=1e-14)
    np.testing.assert_allclose(J[0], grasp.J, rtol=0, atol=1e-14)
    assert L[0] == grasp.link_size
    return build_batch_force_qp(
        grasp.hand, grasp.contacts, G, J, L, None if wrench is None else wrench[None], limits=limits
    )


LIMITS = [
    ForceLimits(min_normal=0.5),
    ForceLimits(min_normal=1.0, facets=5, friction_scale=0.7, torque_limits=3.0),
]


@pytest.mark.parametrize("limits", LIMITS, ids=["plain", "torque limits"])
@pytest.mark.parametrize("hand_name", ["allegro", "trifinger soft", "default", "random planar"])
def test_the_batched_qp_is_build_internal_force_qps_problem(hand_name, limits, request):
    if hand_name == "random planar":  # 4 planar pads with moment limits, 8 joints
        grasp = random_case(4).grasp
        limits = dataclasses.replace(
            limits,
            planar=PlanarLimits(torsion_mu=0.01, half_sizes=(0.005, 0.008)),
            torque_limits=None if limits.torque_limits is None else 2.0,
        )
    elif hand_name == "default":
        grasp = load_grasp_file(default_grasp_path()).grasp
    elif hand_name == "allegro":
        grasp = load_grasp_file(default_grasp_path()).grasp
        models = [SoftFinger(0.6, 0.01, stiffness=[1e3, 1e3, 2e3, 0.5])] * 4
        grasp = Grasp(
            grasp.hand,
            grasp.q,
            [Contact(c.link, c.point, c.normal, m) for c, m in zip(grasp.contacts, models)],
            joint_stiffness=3.0,
            object_origin=grasp.object_origin,
        )
    else:
        grasp = trifinger_grasp(
            request.getfixturevalue("trifinger"),
            SoftFinger(0.8, 0.02, stiffness=[2e3, 2e3, 2e3, 0.1]),
        )
    wrench = np.array([0.1, -0.2, -0.5, 0.002, 0.001, -0.003])
    ref = build_internal_force_qp(grasp, wrench, limits=limits)
    qp = batch_qp_of(grasp, limits, wrench)
    r = int(qp.rank[0])
    assert r == ref.A.shape[0]
    # the same equations up to the signs and rounding of the SVD: the same projector onto
    # their row space and the same least-norm solution
    A, pinv, ref_pinv = qp.A[0, :r], np.linalg.pinv(qp.A[0, :r]), np.linalg.pinv(ref.A)
    np.testing.assert_allclose(pinv @ A, ref_pinv @ ref.A, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pinv @ qp.b[0, :r], ref_pinv @ ref.b, rtol=0, atol=1e-12)
    assert not qp.A[0, r:].any() and not qp.b[0, r:].any()
    np.testing.assert_array_equal(np.diag(qp.weights[0]), ref.H)
    np.testing.assert_allclose(qp.C[0], ref.C, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(qp.l[0], ref.l)
    np.testing.assert_array_equal(qp.u[0], ref.u)
    assert qp.scale[0] == ref.scale and not qp.outside[0]


def test_frames_from_normals_are_the_contacts_frames(allegro):
    rng = np.random.default_rng(5)
    normals = rng.normal(size=(20, 2, 3)) * rng.uniform(0.5, 2.0, (20, 2, 1))
    normals[0, 0] = [0.0, 0.0, 3.0]  # an axis: the least aligned world axis decides
    tangent = np.array([0.3, 1.0, 0.2])
    frames = frames_from_normals(normals, [None, tangent])
    for g in range(20):
        for i, hint in enumerate([None, tangent]):
            c = Contact("link_3.0_tip", np.zeros(3), normals[g, i], PointContact(0.5), tangent=hint)
            np.testing.assert_allclose(frames[g, i], c.rotation, rtol=0, atol=1e-15)
    bad = frames_from_normals(np.array([[[0.0, 0, 0], [0, 0, 1.0]]]), [None, [0, 0, 2.0]])
    assert np.isnan(bad).all()  # a zero normal, a hint along the normal: Contact refuses both


# -- forces, status and K against the single-grasp path ----------------------------------------
@pytest.mark.parametrize("n_jobs", [1, 2])
def test_allegro_batch_forces_equal_select_internal_forces(n_jobs, monkeypatch):
    spec = load_grasp_file(default_grasp_path())
    grasp = spec.grasp
    limits = spec.internal_forces.problem.limits  # min_normal 1 N, friction 0.8, URDF torques
    qs = near(grasp, 12, seed=1, spread=0.04)
    wrenches = np.tile(spec.external_wrench, (12, 1))
    ev = StiffnessEvaluator.from_grasp(grasp)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraspinWarning)  # riding contacts may point inward
        out = ev.batch(qs, forces=limits, external_wrenches=wrenches, chunk_size=5, n_jobs=n_jobs)
    check(out, reference(grasp, qs, limits, wrenches), wrenches)
    assert out.forces.shape == (12, grasp.nc) and out.force_status.dtype == np.int8
    assert not out.forces.flags.writeable
    # row 0 at the file's own q is the grasp file's selection
    spec_ref = load_grasp_file(default_grasp_path()).internal_forces.forces
    q0 = ev.batch(grasp.q[None], forces=limits, external_wrenches=wrenches[:1])
    np.testing.assert_allclose(
        q0.forces[0], spec_ref, rtol=0, atol=FORCE_TOL * np.abs(spec_ref).max()
    )


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_given_points_and_normals_and_a_heavy_load_some_infeasible(n_jobs, trifinger):
    grasp = trifinger_grasp(trifinger, PointContact(0.4, stiffness=2e3))
    qs = near(grasp, 16, seed=2, spread=0.05)
    riders = [riding(grasp, q) for q in qs]
    points = np.array([[c.point for c in cs] for cs in riders])
    normals = np.array([[c.normal for c in cs] for cs in riders])
    # contacts without tangent hints: frames from the normals alone, on both paths
    contacts = [[Contact(c.link, c.point, c.normal, c.model) for c in cs] for cs in riders]
    # loads that the cones (mu = 0.4) or the torque limits cannot hold in some configurations
    rng = np.random.default_rng(3)
    wrenches = np.zeros((16, 6))
    wrenches[:, :3] = rng.uniform(-1, 1, (16, 3)) * [1.8, 1.8, 3.6]
    limits = ForceLimits(min_normal=0.3, torque_limits=0.6)
    ev = StiffnessEvaluator(trifinger, contacts[0], joint_stiffness=0.5)
    with pytest.warns(GraspinWarning) as record:
        out = ev.batch(
            qs,
            points,
            normals,
            forces=limits,
            external_wrenches=wrenches,
            chunk_size=5,
            n_jobs=n_jobs,
        )
    refs = reference(grasp, qs, limits, wrenches, contacts, origin=False)  # O: centroid
    infeasible = [g for g, (_, r) in enumerate(refs) if isinstance(r, InfeasibleError)]
    assert 0 < len(infeasible) < 16  # both kinds are tested
    torque = [g for g in infeasible if "joint torque limits" in str(refs[g][1])]
    assert 0 < len(torque) < len(infeasible)  # infeasible by the cones and by the torques
    check(out, refs, wrenches)
    messages = [str(w.message) for w in record if "no contact forces" in str(w.message)]
    assert len(messages) == 1
    assert re.search(
        rf"^{len(infeasible)} of 16 grasps have no contact forces within the limits "
        rf"\({len(infeasible)} infeasible, 0 not converged\).*first: grasp "
        rf"{infeasible[0]}, infeasible: infeasible: ",
        messages[0],
    )


def test_a_load_outside_the_grasp_matrixs_range_is_infeasible(two_finger):
    # two point contacts transmit no moment about their line (the x axis)
    grasp = two_finger_grasp(two_finger)
    qs = near(grasp, 6, seed=4, spread=0.02)
    wrenches = np.zeros((6, 6))  # no load: a squeeze, feasible
    wrenches[::2, 3] = 0.01  # a moment about x in every other grasp: outside G's range
    limits = ForceLimits(min_normal=1.0)
    ev = StiffnessEvaluator.from_grasp(grasp)
    with pytest.warns(GraspinWarning, match=r"3 of 6 grasps have no contact forces") as record:
        out = ev.batch(qs, forces=limits, external_wrenches=wrenches)
    assert record[0].filename == __file__  # at the caller's line
    check(out, reference(grasp, qs, limits, wrenches), wrenches)
    np.testing.assert_array_equal(out.force_status, [1, 0] * 3)


def test_grasps_the_batched_solve_gives_up_take_the_single_grasp_path(monkeypatch, allegro):
    # one working-set change solves nothing: every grasp is settled by the single-grasp
    # path, and the results are the same
    spec = load_grasp_file(default_grasp_path())
    qs = near(spec.grasp, 4, seed=6, spread=0.03)
    limits = ForceLimits(min_normal=0.5)
    monkeypatch.setattr(batch_forces, "BATCH_MAX_ITER", 1)
    out = StiffnessEvaluator.from_grasp(spec.grasp).batch(qs, forces=limits)
    check(out, reference(spec.grasp, qs, limits))


RANDOM_SEEDS = [0, 1, 2, 3, 4, 7, 8, 9, 10, 11]  # point, soft-finger, planar; 2-5 fingers


@pytest.mark.parametrize("seed", RANDOM_SEEDS)
def test_random_hands_batch_forces_equal_select_internal_forces(seed):
    case = random_case(seed)
    assert case.grasp is not None and not any(c.model.rolls for c in case.contacts)
    grasp = case.grasp
    qs = near(grasp, 6, seed=seed, spread=0.02)
    rng = np.random.default_rng(seed)
    wrenches = np.hstack([rng.normal(size=(6, 3)), 0.01 * rng.normal(size=(6, 3))])
    wrenches[1::2] = 0.0  # squeezes, feasible also where two point contacts leave a free axis
    limits = ForceLimits(min_normal=0.5, facets=6)
    points = np.array([[c.point for c in riding(grasp, q)] for q in qs])
    normals = np.array([[c.normal for c in riding(grasp, q)] for q in qs])
    # given points and normals, frames from the contacts' own tangent hints, on both paths
    contacts = [
        [
            Contact(c.link, p, nrm, c.model, tangent=c.tangent)
            for c, p, nrm in zip(grasp.contacts, ps, ns)
        ]
        for ps, ns in zip(points, normals)
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraspinWarning)
        out = batch_stiffness(
            grasp.hand,
            qs,
            grasp.contacts,
            points,
            normals,
            joint_stiffness=grasp.joint_stiffness,
            forces=limits,
            object_origins=np.tile(grasp.object_origin, (6, 1)),
            external_wrenches=wrenches,
        )
    refs = reference(grasp, qs, limits, wrenches, contacts)
    check(out, refs, wrenches)
    assert (out.force_status[1::2] == 0).all()  # the squeezes hold (the loads may not)


def test_the_batched_solve_alone_gives_the_single_grasp_forces(trifinger):
    grasp = trifinger_grasp(trifinger, PointContact(0.8, stiffness=2e3))
    qp = batch_qp_of(grasp, LIMITS[0], None)
    forces, passed = solve_batch_force_qp(qp)
    ref = select_internal_forces(grasp, limits=LIMITS[0]).forces
    assert passed.tolist() == [True]
    np.testing.assert_allclose(forces[0], ref, rtol=0, atol=FORCE_TOL * np.abs(ref).max())


# -- refusals -----------------------------------------------------------------------------------
def test_what_the_batched_selection_cannot_take_is_refused(allegro, default_grasp):
    ev = StiffnessEvaluator.from_grasp(default_grasp)
    with pytest.raises(InvalidInputError, match=r"torque_limits must have 16 entries"):
        ev.batch(
            default_grasp.q[None], forces=ForceLimits(min_normal=1.0, torque_limits=[1.0, 2.0])
        )
    rolling = [
        Contact(c.link, c.point, c.normal, RollingContact(0.5, 0.012, 0.035))
        for c in default_grasp.contacts
    ]
    grasp = Grasp(allegro, default_grasp.q, rolling, joint_stiffness=3.0)
    with pytest.raises(InvalidInputError, match=r"neither roll nor have zero-length springs"):
        StiffnessEvaluator.from_grasp(grasp).batch(grasp.q[None], forces=ForceLimits(min_normal=1))


# -- graspin batch --------------------------------------------------------------------------------
def test_run_batch_file_selects_each_configurations_forces(tmp_path):
    spec = load_grasp_file(default_grasp_path())
    qs = near(spec.grasp, 5, seed=7, spread=0.03)
    npz = tmp_path / "q.npz"
    np.savez(npz, q=qs)
    out = tmp_path / "out.npz"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraspinWarning)
        assert run_batch_file(default_grasp_path(), npz, out, chunk_size=2) == 5
    limits = spec.internal_forces.problem.limits
    wrenches = np.tile(spec.external_wrench, (5, 1))  # the file's load at every configuration
    refs = reference(spec.grasp, qs, limits, wrenches)
    with np.load(out) as data:
        assert data["force_status_names"].tolist() == list(FORCE_STATUS)
        for g, (single, ref) in enumerate(refs):
            assert data["force_status"][g] == 0
            np.testing.assert_allclose(
                data["forces"][g], ref.forces, rtol=0, atol=FORCE_TOL * np.abs(ref.forces).max()
            )
            K = single.stiffness(data["forces"][g], external_wrench=wrenches[g]).K
            np.testing.assert_allclose(data["K"][g], K, rtol=0, atol=K_RTOL * np.abs(K).max())


def write_grasp_file(tmp_path, forces_table: str):
    text = default_grasp_path().read_text()
    head = text[: text.index("[forces]")]
    path = tmp_path / "grasp.toml"
    path.write_text(head + "[forces]\n" + forces_table)
    return path


def test_run_batch_file_refuses_what_it_cannot_select(tmp_path):
    spec = load_grasp_file(default_grasp_path())
    npz = tmp_path / "q.npz"
    np.savez(npz, q=np.array([spec.grasp.q]))
    lp = write_grasp_file(tmp_path, 'method = "qp"\nmin_normal = 1.0\nobjective = "sum_normal"\n')
    with pytest.raises(InvalidInputError, match=r"objective = .sum_normal.: a batch selects"):
        run_batch_file(lp, npz, tmp_path / "out.npz")
    values = ", ".join(f"{x:.17g}" for x in spec.forces)
    given = write_grasp_file(
        tmp_path, f"values = [{values}]\nexternal_wrench = [0, 0, -0.4905, 0, 0, 0]\n"
    )
    # forces given as values hold at the file's q only: dropping them must be asked for
    with pytest.raises(
        InvalidInputError,
        match=r"\[forces\] \(given at the file's q\).*"
        r"--structural",
    ):
        run_batch_file(given, npz, tmp_path / "out.npz")
    assert not (tmp_path / "out.npz").exists()


# -- the README's example -------------------------------------------------------------------------
def test_the_readme_example_of_qp_forces_prints_what_the_readme_shows(capsys):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()

    def block(language, after):
        start = text.index(f"```{language}\n", text.index(after)) + len(language) + 4
        return text[start : text.index("```", start)]

    namespace = {"__name__": "readme"}
    exec(compile(block("python", "## Many grasps"), "README.md", "exec"), namespace)
    capsys.readouterr()
    section = "### Forces selected by QP for many grasps"
    exec(compile(block("python", section), "README.md", "exec"), namespace)
    assert capsys.readouterr().out == block("text", section)


def test_run_batch_file_marks_the_configurations_without_forces(tmp_path):
    # torque limits of 0.2 N·m hold the ball at some configurations near the file's q only
    spec = load_grasp_file(default_grasp_path())
    limits_text = ", ".join(["0.2"] * spec.grasp.hand.nv)
    path = write_grasp_file(
        tmp_path,
        'method = "qp"\nmin_normal = 1.0\nfriction_scale = 0.8\n'
        f"torque_limits = [{limits_text}]\nexternal_wrench = [0, 0, -0.4905, 0, 0, 0]\n",
    )
    qs = near(spec.grasp, 8, seed=7, spread=0.05)
    npz = tmp_path / "q.npz"
    np.savez(npz, q=qs)
    out = tmp_path / "out.npz"
    with pytest.warns(GraspinWarning, match=r"grasps have no contact forces within the limits"):
        assert run_batch_file(path, npz, out, chunk_size=3, n_jobs=2) == 8
    limits = load_grasp_file(path).internal_forces.problem.limits
    refs = reference(spec.grasp, qs, limits, np.tile(spec.external_wrench, (8, 1)))
    infeasible = [isinstance(r, InfeasibleError) for _, r in refs]
    assert 0 < sum(infeasible) < 8
    with np.load(out) as data:
        np.testing.assert_array_equal(data["force_status"], np.array(infeasible, dtype=int))
        assert np.isnan(data["K"][infeasible]).all() and np.isnan(data["forces"][infeasible]).all()
        assert np.isfinite(data["K_structural"]).all()  # the structural K needs no forces
        feasible = ~np.array(infeasible)
        expected = np.array([r.forces for (_, r), ok in zip(refs, feasible) if ok])
        np.testing.assert_allclose(
            data["forces"][feasible], expected, rtol=0, atol=FORCE_TOL * np.abs(expected).max()
        )
