"""Benchmark: how long graspin takes to give a grasp's stiffness, against Pinocchio's floor.

    python benchmarks/run.py [--quick] [--json out.json] [--markdown out.md] [--batch N]

For the Allegro hand (4 contacts), trifinger_edu (3) and Cutkosky & Wright's planar two-finger
hand (2), the median time per evaluation, all measured in this one run, of

  (a)  the full stiffness (kinematics, structural and geometric terms) from a configuration:
       a1 the user path ``Grasp(hand, q, contacts, ...).stiffness(forces)`` (building the
       Grasp: a Pinocchio model with contact frames; the analyses of the result are lazy);
       a2 the re-evaluation method ``StiffnessEvaluator.stiffness(q, points, normals, forces)``
       (K only); a3 batched, per grasp, ``StiffnessEvaluator.batch`` over N grasps with
       different configurations, contacts and forces (K only, and with the analysis);
  (b)  the structural part alone, the same three ways;
  (c)  the Pinocchio floor: ``computeJointJacobians`` plus one ``getFrameJacobian`` per contact;
  (d)  the nonlinear alternative: central differences of ``QuasiStaticSolver`` (12 solves);
  (e)  the internal-force QP (``select_internal_forces``, DAQP), cold and warm-started;
  (f)  one stiffness design (``design_joint_stiffness``, a diagonal Kq for the K of 1.5 times
       the grasp's gains, from its own gains).

Each row is timed in rounds that alternate with the floor (c): a round times the floor, then
the row, each the fastest of 3 ``timeit`` runs; a row's time is the median over its rounds and
its ratio to the floor the median of the rounds' ratios. The machine is shared and its speed
drifts within a run, so absolute numbers move with its load (printed); the paired ratios move
much less.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from graspin.contacts.contact import Contact
from graspin.contacts.models import PointContact
from graspin.design.api import design_joint_stiffness
from graspin.exceptions import GraspinError, GraspinWarning
from graspin.fast import compiled
from graspin.fast.evaluator import StiffnessEvaluator
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.io.grasp_file import default_grasp_path, load_grasp_file
from graspin.mechanics.quasistatic import QuasiStaticSolver

TARGET_SINGLE = 12.0  # (a) single re-evaluation within 12× the floor (c)
TARGET_BATCH = 4.0  # (a) batched, per grasp, within 4× the floor (c)


# -- the three grasps ---------------------------------------------------------------------------
def allegro_grasp():
    """The bundled default grasp: the Allegro right hand holding a ball, 5 N squeeze forces."""
    grasp = load_grasp_file(default_grasp_path()).grasp
    # the default's QP forces hold the ball's weight; the benchmark keeps a self-balanced
    # 5 N squeeze, f0 − G⁺ G f0
    f0 = np.tile([0.0, 0.0, -5.0], len(grasp.contacts))
    return grasp, f0 - np.linalg.pinv(grasp.G) @ (grasp.G @ f0)


def trifinger_grasp():
    """trifinger_edu, fingers bent alike, compliant point contacts squeezing 2 N each."""
    hand = Hand.from_example("trifinger_edu")
    q = np.tile([0.2, 0.6, -1.3], 3)
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    points = np.array([data.oMf[hand.link_frame_id(f.tip)].translation for f in hand.fingers])
    centre = np.array([0.0, 0.0, points[0, 2]])
    normals = points - centre
    model = PointContact(0.8, stiffness=2e3)
    contacts = [Contact(f.tip, p, n, model) for f, p, n in zip(hand.fingers, points, normals)]
    grasp = Grasp(hand, q, contacts, joint_stiffness=0.5, object_origin=centre)
    return grasp, np.tile([0.0, 0.0, -2.0], 3)  # pressing: n component −2 N


def two_finger_grasp():
    """Cutkosky & Wright's two planar fingers squeezing the rectangle (w = 0.05 m) with 1 N each."""
    hand = Hand.from_example("cutkosky_two_finger")
    w = 0.05
    model = PointContact(0.5, stiffness=1e3)
    contacts = [
        Contact("left_tip", [-w / 2, 0, 0], [-1.0, 0, 0], model),
        Contact("right_tip", [w / 2, 0, 0], [1.0, 0, 0], model),
    ]
    grasp = Grasp(hand, hand.neutral(), contacts, joint_stiffness=[100, 100, 1] * 2)
    return grasp, np.array([0.0, 0.0, -1.0] * 2)


HANDS = {"allegro_right": allegro_grasp, "trifinger_edu": trifinger_grasp,
         "cutkosky_two_finger": two_finger_grasp}


def perturbed_grasps(grasp, forces, n, seed=0, spread=0.05):
    """Grasps near ``grasp``: q + noise, contacts riding on the links, balanced forces.

    q is perturbed by up to ``spread`` [rad or m] per joint; the forces are made to balance
    each grasp by the minimum-norm correction f − G⁺(G f).
    """
    rng = np.random.default_rng(seed)
    hand = grasp.hand
    qs = grasp.q + spread * rng.uniform(-1, 1, (n, hand.nq))
    model, data = hand.model, hand.model.createData()
    # each contact's placement in its link's joint frame, at the grasp's configuration
    joints = [model.frames[hand.link_frame_id(c.link)].parentJoint for c in grasp.contacts]
    pin.forwardKinematics(model, data, grasp.q)
    local = [data.oMi[j].actInv(pin.SE3(c.rotation, c.point))
             for j, c in zip(joints, grasp.contacts)]
    points, normals, F = [], [], []
    for q in qs:
        pin.forwardKinematics(model, data, q)
        placed = [data.oMi[j] * lM for j, lM in zip(joints, local)]
        p = np.array([M.translation for M in placed])
        R = np.array([M.rotation for M in placed])
        # the evaluator keeps each contact's tangent hint, so the reference does too
        contacts = [Contact(c.link, pi, Ri[:, 2], c.model, tangent=c.tangent)
                    for c, pi, Ri in zip(grasp.contacts, p, R)]
        with warnings.catch_warnings():
            # contacts riding on perturbed links are not on one object: their normals may
            # point toward each other (Grasp warns); only G is needed here
            warnings.simplefilter("ignore", GraspinWarning)
            G = Grasp(grasp.hand, q, contacts, joint_stiffness=grasp.joint_stiffness,
                      object_origin=grasp.object_origin).G
        F.append(forces - np.linalg.pinv(G) @ (G @ forces))
        points.append(p)
        normals.append(R[:, :, 2])
    return qs, np.array(points), np.array(normals), np.array(F)


# -- timing -------------------------------------------------------------------------------------
def per_call(fn, repeat, number) -> float:
    """Fastest seconds per call over ``repeat`` runs of ``number`` calls."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def paired(fn, floor, number, floor_number, rounds, per=1):
    """Time ``fn`` against the floor, round by round.

    Each round times the floor, then ``fn`` (fastest of 3 runs each), so that both see the
    same load; the machine is shared and its speed drifts by 2× within a run.

    Returns:
        (median seconds per evaluation, median of the rounds' ratios to the floor, the
        smallest ratio).
    """
    times, ratios = [], []
    for _ in range(rounds):
        t_floor = per_call(floor, 3, floor_number)
        t = per_call(fn, 3, number) / per
        times.append(t)
        ratios.append(t / t_floor)
    return statistics.median(times), statistics.median(ratios), min(ratios)


def bench_hand(name, quick, batch_n):
    grasp, forces = HANDS[name]()
    hand, k = grasp.hand, len(grasp.contacts)
    repeat, scale = (5, 0.2) if quick else (7, 0.5)
    rounds = 5 if quick else 9

    def n(count):
        return max(1, int(count * scale))

    model = grasp.model
    data = model.createData()
    q = np.array(grasp.q)

    def floor():
        pin.computeJointJacobians(model, data, q)
        for fid in grasp.frame_ids:
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)

    contacts = grasp.contacts
    points = np.array([c.point for c in contacts])
    normals = np.array([c.normal for c in contacts])
    ev = StiffnessEvaluator(hand, contacts, joint_stiffness=grasp.joint_stiffness)
    compiled.wait()  # the compiled path, not the exact one it takes while compiling
    origin = np.array(grasp.object_origin)
    Kq = grasp.joint_stiffness

    def user_full():
        Grasp(hand, q, contacts, joint_stiffness=Kq, object_origin=origin).stiffness(forces)

    def user_structural():
        Grasp(hand, q, contacts, joint_stiffness=Kq, object_origin=origin).stiffness()

    def eval_full():
        ev.stiffness(q, points, normals, forces, object_origin=origin)

    def eval_structural():
        ev.stiffness(q, points, normals, object_origin=origin)

    qs, P, N, F = perturbed_grasps(grasp, forces, batch_n)
    origins = np.broadcast_to(origin, (batch_n, 3))

    def batch(loaded, analyse):
        def run():
            ev.batch(qs, P, N, F if loaded else None, object_origins=origins, analyse=analyse)
        return run

    solver = QuasiStaticSolver(grasp, forces)
    directions = np.eye(6)
    probe = grasp.stiffness(forces)
    if probe.free.shape[1] or probe.rigid.shape[1]:
        directions = probe.modes  # free and blocked motions have nothing to difference

    def finite_differences():
        solver.wrench_jacobian(directions)

    rows, ratios, best = {}, {}, {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraspinWarning)
        fn_floor = n(5000)
        rows["c_floor"] = statistics.median(per_call(floor, 3, fn_floor) for _ in range(rounds))
        for key, fn, number, per in (
            ("a1_user_full", user_full, n(20), 1),
            ("a2_eval_full", eval_full, n(1000), 1),
            ("a3_batch_full", batch(True, False), 1, batch_n),
            ("a3_batch_full_analysed", batch(True, True), 1, batch_n),
            ("b1_user_structural", user_structural, n(20), 1),
            ("b2_eval_structural", eval_structural, n(1000), 1),
            ("b3_batch_structural", batch(False, False), 1, batch_n),
        ):
            rows[key], ratios[key], best[key] = paired(fn, floor, number, fn_floor,
                                                       rounds if per > 1 or number > 50 else 3,
                                                       per)
        rows["d_quasistatic_fd"] = per_call(finite_differences, max(3, repeat // 3), 1)
        qp_seconds, qp_ratios = qp_rows(grasp, repeat, n, rounds)
        rows.update(qp_seconds)
        batch_qp, batch_qp_ratios = qp_batch_rows(grasp, forces, batch_n, max(3, rounds // 3))
        rows.update(batch_qp)
        rows.update(design_rows(grasp, forces, repeat, n))
        slip_seconds, slip_ratios = slip_rows(grasp, forces, rounds, n)
        rows.update(slip_seconds)
        # a second floor measurement, to see how much the load moved during the run
        rows["c_floor_again"] = per_call(floor, 3, fn_floor)
    ratios = {
        "a1/c": ratios["a1_user_full"],
        "a2/c": ratios["a2_eval_full"],
        "a3/c": ratios["a3_batch_full"],
        "a3_analysed/c": ratios["a3_batch_full_analysed"],
        "b2/c": ratios["b2_eval_structural"],
        "b3/c": ratios["b3_batch_structural"],
        "d/a1": rows["d_quasistatic_fd"] / rows["a1_user_full"],
        "d/a2": rows["d_quasistatic_fd"] / rows["a2_eval_full"],
        "a2/c best": best["a2_eval_full"],
        "a3/c best": best["a3_batch_full"],
        **batch_qp_ratios,
    }
    ratios.update(qp_ratios)  # (e) against bare DAQP on the same QP, same rounds
    ratios.update(slip_ratios)
    flags = {
        "single_within_12x_floor": ratios["a2/c"] <= TARGET_SINGLE,
        "batch_within_4x_floor": ratios["a3/c"] <= TARGET_BATCH,
    }
    return {"hand": name, "contacts": k, "nv": hand.nv, "nc": grasp.nc, "batch_n": batch_n,
            "seconds": rows, "ratios": ratios, "flags": flags,
            "fd_directions": int(directions.shape[1])}


def nearby_grasps(grasp, count, seed=1, spread=0.02):
    """``count`` grasps of ``grasp``'s hand and contact models near it (:func:`perturbed_grasps`).

    The contacts ride on their links as q moves by up to ``spread`` [rad or m] per joint: the
    same layout (models, limits), other G and J, as a planner's next candidate grasps.
    """
    qs, P, N, _ = perturbed_grasps(grasp, np.zeros(grasp.nc), count, seed=seed, spread=spread)
    grasps = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraspinWarning)
        for q, points, normals in zip(qs, P, N):
            contacts = [Contact(c.link, p, nn, c.model, tangent=c.tangent)
                        for c, p, nn in zip(grasp.contacts, points, normals)]
            grasps.append(Grasp(grasp.hand, q, contacts, joint_stiffness=grasp.joint_stiffness,
                                object_origin=grasp.object_origin))
    return grasps


def qp_rows(grasp, repeat, n, rounds=3):
    """(e): the internal-force QP, cold, warm and on the next grasp, each paired with DAQP.

    The anchors solve the very QPs that ``select_internal_forces`` builds, with its settings,
    by ``daqp.solve`` itself (the solver graspin calls): cold, from no working set; warm,
    from the solution's multipliers; next, each nearby grasp's QP from the previous grasp's
    multipliers. A row's ratio is the median over rounds of row / anchor, both timed in the
    same round (:func:`paired`): the wrapper's overhead factor. proxsuite's own cold and warm
    solves of the same QP (construct, ``init``, ``solve``; one object solved again from x, y,
    z) are timed too: the solver the selection used before.
    """
    try:
        from graspin.forces.limits import ForceLimits
        from graspin.forces.selection import select_internal_forces
    except ImportError:  # pragma: no cover - the module exists in this tree
        return {}, {}
    import proxsuite

    limits = ForceLimits(min_normal=0.5)
    first = select_internal_forces(grasp, limits=limits)
    warm_start = proxsuite.proxqp.InitialGuess.WARM_START

    def arrays(result):
        p = result.problem
        return {k: np.array(getattr(p, k)) for k in ("H", "g", "A", "b", "C", "l", "u")}

    def bare_qp(qp_arrays):
        qp = proxsuite.proxqp.dense.QP(qp_arrays["H"].shape[0], qp_arrays["A"].shape[0],
                                       qp_arrays["C"].shape[0])
        s = qp.settings
        s.eps_abs, s.eps_rel, s.max_iter, s.max_iter_in = 1e-10, 0.0, 300, 100
        s.eps_primal_inf = s.eps_dual_inf = 1e-12
        s.compute_timings = True
        return qp

    QP = arrays(first)
    x, y, z = (np.array(v) for v in (first.qp.x, first.qp.y, first.qp.z))

    def bare_cold():
        qp = bare_qp(QP)
        qp.init(**QP)
        qp.solve()

    held = bare_qp(QP)
    held.init(**QP)
    held.settings.initial_guess = warm_start

    def bare_warm():
        held.solve(x, y, z)

    import daqp

    from graspin.forces import active_set

    def daqp_args(result):
        p, d = result.problem, result.problem.data
        upper, lower = np.concatenate([p.b, p.u]), np.concatenate([p.b, p.l])
        tol = dict(primal_tol=active_set.PRIMAL_TOL * p.scale, dual_tol=active_set.DUAL_TOL,
                   iter_limit=active_set.ITER_LIMIT, eps_prox=0.0)
        return (np.array(p.H), np.array(p.g), np.array(d.rows), upper, lower,
                np.array(d.sense)), tol

    D, D_tol = daqp_args(first)
    multipliers = np.concatenate([first.qp.y, first.qp.z])

    def daqp_cold():
        daqp.solve(*D, **D_tol)

    def daqp_warm():
        daqp.solve(*D, **D_tol, dual_start=multipliers)

    # a grasp solved before in this thread keeps a DAQP workspace and starts from its last
    # working set (InternalForceQPData.active_set_model); "cold" and "next" forget it first,
    # so that they time what they say: no start at all, the previous grasp's solution
    kept = first.problem.data._models

    def cold():
        kept.clear()
        select_internal_forces(grasp, limits=limits)

    def warm():  # the grasp again, from its kept workspace
        select_internal_forces(grasp, limits=limits, warm_start=first)

    # the next grasps: a ring of nearby ones, each warm-started from the one before
    ring = []
    for g in nearby_grasps(grasp, 8):
        try:
            ring.append((g, select_internal_forces(g, limits=limits)))
        except GraspinError:
            continue
    starts = [ring[k - 1][1] for k in range(len(ring))]
    ring_arrays = [arrays(result) for _, result in ring]
    ring_starts = [tuple(np.array(v) for v in (s.qp.x, s.qp.y, s.qp.z)) for s in starts]
    moving = bare_qp(QP)
    moving.init(**ring_arrays[-1])
    moving.settings.initial_guess = warm_start

    def bare_next():
        for qp_arrays, start in zip(ring_arrays, ring_starts):
            moving.update(**qp_arrays, update_preconditioner=True)
            moving.solve(*start)

    ring_daqp = [daqp_args(result) for _, result in ring]
    ring_multipliers = [np.concatenate([s.qp.y, s.qp.z]) for s in starts]

    def daqp_next():
        for (args, tol), start in zip(ring_daqp, ring_multipliers):
            daqp.solve(*args, **tol, dual_start=start)

    ring_kept = [result.problem.data._models for _, result in ring]

    def next_grasp():
        for (g, _), start, models in zip(ring, starts, ring_kept):
            models.clear()
            select_internal_forces(g, limits=limits, warm_start=start)

    rows, ratios = {}, {}
    number = n(50)
    rows["e_bare_cold"] = per_call(daqp_cold, repeat, number)
    rows["e_bare_warm"] = per_call(daqp_warm, repeat, number)
    rows["e_proxsuite_cold"] = per_call(bare_cold, repeat, number)
    rows["e_proxsuite_warm"] = per_call(bare_warm, repeat, number)
    per_ring = max(1, number // len(ring))
    for key, fn, anchor, count, per in (("e_qp_cold", cold, daqp_cold, number, 1),
                                        ("e_qp_warm", warm, daqp_warm, number, 1),
                                        ("e_qp_next", next_grasp, daqp_next, per_ring, len(ring))):
        seconds, ratios[key.replace("e_qp_", "e_") + "/bare"], _ = paired(
            fn, anchor, count, count, rounds)
        rows[key] = seconds / per
    rows["e_bare_next"] = per_call(daqp_next, repeat, per_ring) / len(ring)
    rows["e_proxsuite_next"] = per_call(bare_next, repeat, per_ring) / len(ring)
    # the ring's grasps are visited again, so their own part of the QP (G's SVD, the torque
    # rows) is kept; a grasp's first visit adds this
    from graspin.forces import qp_data

    layout = first.problem.layout
    rows["e_qp_grasp_data"] = per_call(lambda: qp_data._build(grasp, layout), repeat, number)
    iterations = []
    for (g, _), s, models in zip(ring, starts, ring_kept):
        models.clear()
        iterations.append(select_internal_forces(g, limits=limits, warm_start=s).iterations)
    # DAQP's iterations (working-set changes, not times): cold, and the mean over the next grasps
    ratios["e_cold iterations"] = float(first.iterations)
    ratios["e_next iterations"] = float(np.mean(iterations))
    return rows, ratios


def batch_daqp_anchor(problems):
    """A callable timing ``daqp.solve`` alone on the prebuilt ``problems``, one after another.

    The arrays are stacked beforehand as graspin hands them to DAQP
    (:mod:`graspin.forces.active_set`); it returns the seconds of the solves alone.
    """
    import daqp

    from graspin.forces import active_set

    args = []
    for p in problems:
        upper, lower = np.concatenate([p.b, p.u]), np.concatenate([p.b, p.l])
        args.append(((np.array(p.H), np.array(p.g), np.array(p.data.rows), upper, lower,
                      np.array(p.data.sense)),
                     dict(primal_tol=active_set.PRIMAL_TOL * p.scale, dual_tol=active_set.DUAL_TOL,
                          iter_limit=active_set.ITER_LIMIT, eps_prox=0.0)))

    def run():
        start = time.perf_counter()
        for a, kw in args:
            daqp.solve(*a, **kw)
        return time.perf_counter() - start

    return run


def batch_qp_anchor(problems, threads):
    """A callable timing proxsuite's own ``solve_in_parallel`` on the prebuilt ``problems``.

    Each call sets up a fresh ``BatchQP`` (not timed: a solved one would start warm) with the
    settings of graspin's QP wrapper and returns the seconds of the parallel solve alone.
    """
    import proxsuite

    def run():
        batch = proxsuite.proxqp.dense.BatchQP(len(problems))
        for p in problems:
            qp = batch.init_qp_in_place(p.H.shape[0], p.A.shape[0], p.C.shape[0])
            qp.settings.eps_abs, qp.settings.eps_rel = 1e-10, 0.0
            qp.settings.eps_primal_inf = qp.settings.eps_dual_inf = 1e-12
            qp.init(H=p.H, g=p.g, A=p.A, b=p.b, C=p.C, l=p.l, u=p.u)
        start = time.perf_counter()
        proxsuite.proxqp.dense.solve_in_parallel(qps=batch, num_threads=threads)
        return time.perf_counter() - start

    return run


def qp_batch_rows(grasp, forces, batch_n, rounds):
    """(e'): forces selected by QP for N grasps and K at them, batched, per grasp.

    ``StiffnessEvaluator.batch(qs, ..., forces=ForceLimits(min_normal=0.5), n_jobs=cores)``
    (QP set-up, the DAQP solves, checks, then K; worker processes on every core this process
    may use, two here) against ``daqp.solve`` alone (one core) on the same QPs
    prebuilt (``build_internal_force_qp`` per grasp), round by round as ``paired`` times
    against the floor; proxsuite's own ``solve_in_parallel`` on them (all cores) is timed too.
    Only grasps with forces are timed (the single-grasp selection succeeds on each): an
    infeasible one goes on to proxsuite, which runs to its iteration limit.
    """
    try:
        from graspin.exceptions import GraspinError
        from graspin.fast.forces import select_chunk_forces  # noqa: F401
        from graspin.forces.limits import ForceLimits
        from graspin.forces.selection import build_internal_force_qp, solve_internal_force_qp
    except ImportError:  # pragma: no cover - the module exists in this tree
        return {}, {}
    limits = ForceLimits(min_normal=0.5)
    qs, P, N, _ = perturbed_grasps(grasp, forces, batch_n, seed=1, spread=0.02)
    problems, keep = [], []
    for g, (q, p, nrm) in enumerate(zip(qs, P, N)):
        contacts = [Contact(c.link, pi, ni, c.model) for c, pi, ni in zip(grasp.contacts, p, nrm)]
        single = Grasp(grasp.hand, q, contacts, joint_stiffness=grasp.joint_stiffness,
                       object_origin=grasp.object_origin)
        try:
            problem = build_internal_force_qp(single, limits=limits)
            solve_internal_force_qp(single, problem)
        except GraspinError:
            continue
        problems.append(problem)
        keep.append(g)
    qs, P, N, batch_n = qs[keep], P[keep], N[keep], len(keep)
    origins = np.broadcast_to(np.array(grasp.object_origin), (batch_n, 3))
    hint_free = [Contact(c.link, c.point, c.normal, c.model) for c in grasp.contacts]
    ev = StiffnessEvaluator(grasp.hand, hint_free, joint_stiffness=grasp.joint_stiffness)
    threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    anchor = batch_daqp_anchor(problems)
    proxsuite_parallel = batch_qp_anchor(problems, threads)

    def selected():  # on every core this process may use (the "on 2 cores")
        start = time.perf_counter()
        ev.batch(qs, P, N, limits, object_origins=origins, analyse=False, n_jobs=threads)
        return time.perf_counter() - start

    selected()  # first use: the kernel and DAQP are loaded
    times, anchors, ratios = [], [], []
    for _ in range(rounds):
        t_anchor = min(anchor() for _ in range(2)) / batch_n
        t = min(selected() for _ in range(2)) / batch_n
        times.append(t), anchors.append(t_anchor), ratios.append(t / t_anchor)
    status = ev.batch(qs, P, N, limits, object_origins=origins, analyse=False,
                      n_jobs=threads).force_status  # fmt: skip
    rows = {"e_qp_batch": statistics.median(times),
            "e_qp_batch_anchor": statistics.median(anchors),
            "e_qp_batch_proxsuite": min(proxsuite_parallel() for _ in range(2)) / batch_n}
    return rows, {"e_batch/anchor": statistics.median(ratios),
                  "e_batch grasps (all ok)": float(batch_n if (status == 0).all() else -1)}


def design_rows(grasp, forces, repeat, n):
    """(f): one stiffness design: diagonal Kq for the K of 1.5 times the grasp's gains."""
    stiffer = Grasp(grasp.hand, grasp.q, grasp.contacts, object_origin=grasp.object_origin,
                    joint_stiffness=1.5 * np.asarray(grasp.joint_stiffness))
    target = stiffer.stiffness(forces).K

    def design():
        design_joint_stiffness(grasp, target, forces, method="least_squares")

    return {"f_design": per_call(design, max(3, repeat // 2), n(5))}


def slip_limits(grasp):
    """The re-optimising hand's limits: 0.5 N minimum squeeze, the URDF's torque limits."""
    efforts = np.asarray(grasp.hand.model.effortLimit)
    torques = "urdf" if np.all(np.isfinite(efforts)) and np.all(efforts > 0) else 2.0
    return {"min_normal": 0.5, "torque_limits": torques}


def slip_rows(grasp, forces, rounds, n):
    """(s): slip margins along the CLI's nine directions (graspin.forces.margins).

    s_passive / s_active: one direction of a prepared ``SlipAnalysis`` (its shared work done),
    the mean over the nine directions; the passive anchor is three ``np.linalg.solve`` of the
    bordered system's size (nv + nc + 6) with one right-hand side, the re-optimising one
    ``daqp.solve`` of the same LPs (the solver graspin calls first); HiGHS's own solve of
    them (``highspy``: pass the model, run; without highspy, ``scipy.optimize.linprog``) is
    timed too. s_nine: ``slip_margins`` (both hands, nine directions, its
    set-up included), against the floor (c). *_ref: the reference code of one direction
    (``_reference_passive_slip``, ``_reference_active_slip``: everything from scratch).
    """
    from graspin.forces import lp
    from graspin.forces.limits import ForceLimits
    from graspin.forces.margins import SLIP_DIRECTIONS, slip_margins
    from graspin.forces.slip import _reference_active_slip, _reference_passive_slip
    from graspin.forces.slip_analysis import SlipAnalysis

    options = slip_limits(grasp)
    limits = ForceLimits(**options)
    prepared = SlipAnalysis(grasp, forces, limits=limits)
    resisted = []
    for _, d in SLIP_DIRECTIONS:
        d = np.array(d, dtype=float)
        try:
            prepared.passive(d), prepared.active(d)
            resisted.append(d)
        except Exception:  # noqa: BLE001 - a direction the grasp does not resist
            continue
    k = len(resisted)
    size = grasp.hand.nv + grasp.nc + 6
    M = np.random.default_rng(0).normal(size=(size, size)) + size * np.eye(size)
    rhs = np.ones(size)

    def solves():
        for _ in range(3):
            np.linalg.solve(M, rhs)

    def passive():
        for d in resisted:
            prepared.passive(d)

    def active():
        for d in resisted:
            prepared.active(d)

    bare = bare_lp_solves(prepared, resisted)
    bare_daqp = bare_daqp_lp_solves(prepared, resisted)

    def nine():
        slip_margins(grasp, forces, limits=options)

    d0 = resisted[0]

    def passive_ref():
        _reference_passive_slip(grasp, forces, d0)

    def active_ref():
        _reference_active_slip(grasp, d0, limits=limits)

    floor = bench_floor(grasp)
    seconds, ratios = {}, {}
    # several calls per timing: the Python-heavy rows suffer more from a preempted run than
    # their compiled anchors, and the fastest of 3 single calls overstated their ratios 2-3x
    m = n(10)
    # per direction against the anchor's one call (three solves)
    seconds["s_passive"], ratios["s_passive/solves"], _ = paired(
        passive, solves, m, n(200), rounds, k
    )
    seconds["s_passive_solves"] = per_call(solves, 3, n(200))
    seconds["s_active"], ratios["s_active/daqp"], _ = paired(active, bare_daqp, m, m, rounds)
    seconds["s_active"] /= k  # per direction; the ratio is of k directions to k bare solves
    seconds["s_active_daqp"] = per_call(bare_daqp, 3, m) / k
    seconds["s_active_highs"] = per_call(bare, 3, m) / k
    seconds["s_nine"], ratios["s_nine/c"], _ = paired(nine, floor, n(5), n(5000), rounds)
    seconds["s_passive_ref"] = per_call(passive_ref, 3, 1)
    seconds["s_active_ref"] = per_call(active_ref, 3, 1)
    ratios["s_passive_ref/s_passive"] = seconds["s_passive_ref"] / seconds["s_passive"]
    ratios["s_active_ref/s_active"] = seconds["s_active_ref"] / seconds["s_active"]
    ratios["s_nine/(9 refs)"] = seconds["s_nine"] / (
        k * (seconds["s_passive_ref"] + seconds["s_active_ref"])
    )
    ratios["s_lp_backend_highspy"] = float(lp.column_lp_available())
    return seconds, ratios


def bench_floor(grasp):
    """The floor (c) of ``grasp``: computeJointJacobians plus its frame Jacobians."""
    model, data, q = grasp.model, grasp.model.createData(), np.array(grasp.q)

    def floor():
        pin.computeJointJacobians(model, data, q)
        for fid in grasp.frame_ids:
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)

    return floor


def bare_daqp_lp_solves(prepared, directions):
    """``daqp.solve`` of the analysis's LPs, one per direction, as graspin hands them to it."""
    import daqp

    from graspin.forces import active_set

    active = prepared._active
    H = np.zeros((active.g.shape[0],) * 2)
    upper = np.concatenate([active.b, active.hi])
    lower = np.concatenate([active.b, active.lo])
    rows = []
    for d in directions:
        r = np.array(active.rows)
        r[:6, -1] = d
        rows.append(r)
    tol = dict(primal_tol=active_set.PRIMAL_TOL * active.bound_scale, dual_tol=active_set.DUAL_TOL,
               iter_limit=active_set.ITER_LIMIT, eps_prox=active_set.LP_PROX)

    def run():
        for r in rows:
            daqp.solve(H, active.g, r, upper, lower, active.sense, **tol)

    return run


def bare_lp_solves(prepared, directions):
    """HiGHS's own solves of the analysis's LPs, one per direction, without graspin's wrapper."""
    from graspin.forces import lp

    active = prepared._active  # the shared work, built by the first prepared.active call
    A = [np.hstack([active.G, d[:, None]]) for d in directions]
    try:
        import highspy
    except ImportError:
        from scipy.optimize import linprog

        C, lo, hi = active.C, active.lo, active.hi
        up, low = hi < 1e19, lo > -1e19
        A_ub, b_ub = np.vstack([C[up], -C[low]]), np.concatenate([hi[up], -lo[low]])

        def run_linprog():
            for Ai in A:
                linprog(active.g, A_ub=A_ub, b_ub=b_ub, A_eq=Ai, b_eq=-active.w0,
                        bounds=(None, None), method="highs")  # fmt: skip

        return run_linprog
    h = highspy.Highs()
    for option, value in lp.COLUMN_LP_OPTIONS:  # those of graspin.forces.lp.ColumnLP
        h.setOptionValue(option, value)
    models = []
    for Ai in A:
        rows = np.vstack([Ai, active.C])
        nr, nx = rows.shape
        lp_i = highspy.HighsLp()
        lp_i.num_col_, lp_i.num_row_ = nx, nr
        lp_i.col_cost_ = active.g
        lp_i.col_lower_, lp_i.col_upper_ = np.full(nx, -np.inf), np.full(nx, np.inf)
        lo = np.concatenate([-active.w0, np.where(active.lo <= -1e20, -np.inf, active.lo)])
        hi = np.concatenate([-active.w0, np.where(active.hi >= 1e20, np.inf, active.hi)])
        lp_i.row_lower_, lp_i.row_upper_ = lo, hi
        lp_i.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp_i.a_matrix_.num_col_, lp_i.a_matrix_.num_row_ = nx, nr
        lp_i.a_matrix_.start_ = np.arange(0, (nx + 1) * nr, nr, dtype=np.int32)
        lp_i.a_matrix_.index_ = np.tile(np.arange(nr, dtype=np.int32), nx)
        lp_i.a_matrix_.value_ = rows.T.reshape(-1)
        models.append(lp_i)

    def run_highs():
        for lp_i in models:
            h.passModel(lp_i)
            h.run()

    return run_highs


# -- reporting ----------------------------------------------------------------------------------
LABELS = {
    "c_floor": "(c) Pinocchio floor: computeJointJacobians + frame Jacobians",
    "a1_user_full": "(a1) full K, user path: Grasp(...).stiffness(f)",
    "a2_eval_full": "(a2) full K, StiffnessEvaluator.stiffness (re-evaluation)",
    "a3_batch_full": "(a3) full K, batched, per grasp",
    "a3_batch_full_analysed": "(a3') full K + eigenvalues/stability, batched, per grasp",
    "b1_user_structural": "(b1) structural K, user path: Grasp(...).stiffness()",
    "b2_eval_structural": "(b2) structural K, StiffnessEvaluator.stiffness",
    "b3_batch_structural": "(b3) structural K, batched, per grasp",
    "d_quasistatic_fd": "(d) quasi-static solver, central differences",
    "e_qp_cold": "(e) internal-force QP (select_internal_forces), cold",
    "e_qp_warm": "(e) internal-force QP, warm start",
    "e_qp_next": "(e) internal-force QP, next nearby grasp, warm from the previous one",
    "e_bare_cold": "(e) anchor: daqp.solve on that QP, cold",
    "e_bare_warm": "(e) anchor: daqp.solve, that QP again, warm from its multipliers",
    "e_bare_next": "(e) anchor: daqp.solve, the next grasp's QP, warm from the previous one",
    "e_proxsuite_cold": "(e) proxsuite on that QP, cold (construct + init + solve)",
    "e_proxsuite_warm": "(e) proxsuite, that QP again, warm from its solution",
    "e_proxsuite_next": "(e) proxsuite, update to the next grasp's QP + warm solve",
    "e_qp_grasp_data": "(e) a grasp's own part of the QP, first use (SVD of G, torque rows)",
    "e_qp_batch": "(e') QP forces + K, batched (forces=ForceLimits, n_jobs=cores), per grasp",
    "e_qp_batch_anchor": "(e') anchor: daqp.solve on the prebuilt QPs, one by one, per grasp",
    "e_qp_batch_proxsuite": "(e') proxsuite solve_in_parallel on the prebuilt QPs, per grasp",
    "f_design": "(f) one stiffness design (design_joint_stiffness, diagonal Kq)",
    "c_floor_again": "(c) floor again, end of run (load drift)",
}


LABELS.update({
    "s_passive": "(s) passive slip, one direction (prepared SlipAnalysis)",
    "s_passive_solves": "(s) anchor: 3 np.linalg.solve of the bordered system's size",
    "s_active": "(s) re-optimising slip, one direction (prepared, one LP)",
    "s_active_highs": "(s) HiGHS's own solve of the same LP (pass model, run)",
    "s_active_daqp": "(s) anchor: daqp.solve of the same LP (proximal iterations)",
    "s_nine": "(s) slip_margins: nine directions, both hands, set-up included",
    "s_passive_ref": "(s) passive slip, one direction, reference code",
    "s_active_ref": "(s) re-optimising slip, one direction, reference code",
})


def machine():
    versions = {}
    for package in ("graspin", "numpy", "numba", "pin", "proxsuite", "example-robot-data",
                    "scipy", "highspy"):
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = None
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "versions": versions,
        "pinocchio": pin.__version__,
        "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def markdown(results, info) -> str:
    hands = [r["hand"] for r in results]
    lines = [
        f"Machine: {info['cpu']}, {info['cores']} cores, load average "
        f"{', '.join(f'{x:.2f}' for x in info['load_average'] or [])}; Python "
        f"{info['python']}, " + ", ".join(f"{k} {v}" for k, v in info["versions"].items()),
        "",
        "| median time per evaluation [µs] | " + " | ".join(hands) + " |",
        "|---|" + "---:|" * len(hands),
    ]
    for key, label in LABELS.items():
        if all(key in r["seconds"] for r in results):
            cells = " | ".join(f"{r['seconds'][key] * 1e6:.1f}" for r in results)
            lines.append(f"| {label} | {cells} |")
    lines.append("| **ratios** | " + " | ".join("" for _ in hands) + " |")
    for key in results[0]["ratios"]:
        cells = " | ".join(f"{r['ratios'][key]:.1f}" for r in results)
        lines.append(f"| {key} | {cells} |")
    for key in results[0]["flags"]:
        cells = " | ".join("yes" if r["flags"][key] else "**no**" for r in results)
        lines.append(f"| {key} | {cells} |")
    lines.append(
        "| contacts / nv / nc / batch N | "
        + " | ".join(f"{r['contacts']} / {r['nv']} / {r['nc']} / {r['batch_n']}" for r in results)
        + " |"
    )
    return "\n".join(lines) + "\n"


# -- scaling: hands of 2–5 fingers and up to 24 joints --------------------------------------
SCALING_HANDS = {  # name: (fingers, joints per finger) of a seeded random_hand_urdf, or a file
    "random 2×3": (2, 3),
    "random 3×4": (3, 4),
    "random 4×4": (4, 4),
    "random 5×4": (5, 4),
    "random 4×6": (4, 6),
    "three_finger_mjcf": "three_finger_mjcf",
}


def scaling_grasp(name):
    """A squeeze grasp of hand ``name``: tip contacts, outward normals, 5 N pressing each."""
    from graspin.hands.synthetic import random_hand_urdf

    spec = SCALING_HANDS[name]
    if isinstance(spec, str):
        hand = Hand.from_example(spec)
        q = 0.5 * (hand.model.lowerPositionLimit + hand.model.upperPositionLimit)
    else:
        rng = np.random.default_rng([41, *spec])
        hand = Hand.from_xml(random_hand_urdf(rng, *spec))
        q = rng.uniform(-0.5, 0.5, hand.nq)
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    points = np.array([data.oMf[hand.link_frame_id(f.tip)].translation for f in hand.fingers])
    centre = points.mean(axis=0)
    model = PointContact(0.8, stiffness=2e3)
    contacts = [Contact(f.tip, p, p - centre, model) for f, p in zip(hand.fingers, points)]
    grasp = Grasp(hand, q, contacts, joint_stiffness=2.0, object_origin=centre)
    f0 = np.tile([0.0, 0.0, -5.0], len(contacts))
    return grasp, f0 - np.linalg.pinv(grasp.G) @ (grasp.G @ f0)


def scaling_rows(quick: bool, batch_n: int) -> list[dict]:
    """Rows a1, a2, a3 and the QP (e, cold) against the floor (c), per hand of SCALING_HANDS."""
    rows = []
    for name in SCALING_HANDS:
        print(f"scaling: {name} ...", file=sys.stderr)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GraspinWarning)  # random hands: geometry, cones
            rows.append(scaling_row(name, quick, batch_n))
    return rows


def scaling_row(name: str, quick: bool, batch_n: int) -> dict:
    from graspin.exceptions import GraspinError
    from graspin.forces.limits import ForceLimits
    from graspin.forces.selection import select_internal_forces

    rounds, scale = (3, 0.2) if quick else (5, 0.5)

    def n(count):
        return max(1, int(count * scale))

    grasp, forces = scaling_grasp(name)
    hand, contacts, q = grasp.hand, grasp.contacts, np.array(grasp.q)
    model, data = grasp.model, grasp.model.createData()

    def floor():
        pin.computeJointJacobians(model, data, q)
        for fid in grasp.frame_ids:
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)

    points = np.array([c.point for c in contacts])
    normals = np.array([c.normal for c in contacts])
    origin, Kq = np.array(grasp.object_origin), grasp.joint_stiffness
    ev = StiffnessEvaluator(hand, contacts, joint_stiffness=Kq)
    compiled.wait()
    qs, P, N, F = perturbed_grasps(grasp, forces, batch_n)
    origins = np.broadcast_to(origin, (batch_n, 3))
    limits = ForceLimits(min_normal=0.5)

    def user():
        Grasp(hand, q, contacts, joint_stiffness=Kq, object_origin=origin).stiffness(forces)

    def single():
        ev.stiffness(q, points, normals, forces, object_origin=origin)

    def batch():
        ev.batch(qs, P, N, F, object_origins=origins)

    def qp():
        select_internal_forces(grasp, limits=limits)

    timed = {"a1": (user, n(20), 1), "a2": (single, n(1000), 1), "a3": (batch, 1, batch_n)}
    try:
        qp()
        timed["e"] = (qp, n(50), 1)
    except GraspinError:  # no internal forces within the limits: no QP row
        pass
    fn_floor = n(5000)
    ratios = {key: paired(fn, floor, number, fn_floor, rounds, per)[1]
              for key, (fn, number, per) in timed.items()}
    return {"hand": name, "nv": hand.nv, "contacts": len(contacts), "nc": grasp.nc,
            "floor": per_call(floor, 3, fn_floor), "ratios": ratios}


def scaling_markdown(rows) -> str:
    lines = ["| hand | nv | contacts | nc | floor [µs] | a1/c | a2/c | a3/c | e (QP, cold)/c |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        cells = [f"{r['ratios'][k]:.1f}" if k in r["ratios"] else "—"
                 for k in ("a1", "a2", "a3", "e")]
        lines.append(f"| {r['hand']} | {r['nv']} | {r['contacts']} | {r['nc']} | "
                     f"{r['floor'] * 1e6:.1f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# -- startup: import and first use, in fresh processes ----------------------------------------
FIRST_USE = """
import json, os, sys, time
t0 = time.perf_counter()
import numpy as np
import graspin
from graspin.io.grasp_file import load_grasp_file
t_import = time.perf_counter() - t0
grasp = load_grasp_file(graspin.default_grasp_path()).grasp
f0 = np.tile([0.0, 0.0, -5.0], len(grasp.contacts))
forces = f0 - np.linalg.pinv(grasp.G) @ (grasp.G @ f0)
ev = graspin.StiffnessEvaluator.from_grasp(grasp)
t1 = time.perf_counter()
K = ev.stiffness(grasp.q, forces=forces)
t_eval = time.perf_counter() - t1
t_first = time.perf_counter() - t0
from graspin.fast import compiled
ready_at_first = compiled.ready()
t_ready = None
if sys.argv[1] == "wait":
    compiled.wait()
    t_ready = time.perf_counter() - t0
print(json.dumps(dict(import_graspin=t_import, first_evaluation=t_eval, first_result=t_first,
                      ready=t_ready, kernels_ready_at_first=ready_at_first)))
sys.stdout.flush()
os._exit(0)  # not waiting for a compile still running in the background
"""


def fresh_process(code, *args, env=None) -> str:
    """The stdout of ``python -c code args`` in a fresh interpreter (raises on failure).

    Bytecode is written and read (PYTHONDONTWRITEBYTECODE dropped), as in an installed package,
    whose modules pip compiles: else each import would compile every changed module anew.
    """
    env = dict(os.environ if env is None else env)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    result = subprocess.run([sys.executable, "-c", code, *args], capture_output=True,
                            text=True, env=env, timeout=900, check=False)
    if result.returncode:
        raise RuntimeError(f"benchmark subprocess failed: {result.stderr[-2000:]}")
    return result.stdout


def import_seconds(module: str) -> float:
    code = f"import time\nt = time.perf_counter()\nimport {module}\nprint(time.perf_counter() - t)"
    return float(fresh_process(code))


def first_use(cache_dir, wait: bool) -> dict:
    """The first-use timings of a fresh process; ``cache_dir`` None: numba's usual cache."""
    env = None if cache_dir is None else dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    return json.loads(fresh_process(FIRST_USE, "wait" if wait else "no", env=env))


def startup_rows(quick: bool, cold_compile: bool) -> dict:
    """Import and first-use times [s] in fresh processes, and their ratios to ``import pinocchio``.

    Imports alternate (pinocchio, graspin) for several rounds, medians reported. First use:
    a process that imports graspin, loads the default grasp, builds a StiffnessEvaluator and
    evaluates the full K once, with numba's cache in a new empty folder (as after
    ``pip install``) and with the usual one, which this run's evaluations have filled;
    ``ready``: until the compiled kernels are ready.
    """
    rounds = 3 if quick else 7
    pins, graspins, empty, warm = [], [], [], []
    with tempfile.TemporaryDirectory(prefix="graspin-numba-") as folder:
        compiled.wait()  # the usual cache holds the kernels (compiled or loaded here)
        import_seconds("graspin")  # writes the bytecode of changed modules, untimed
        for i in range(rounds):
            pins.append(import_seconds("pinocchio"))
            graspins.append(import_seconds("graspin"))
            if i < max(1, rounds // 2):
                empty.append(first_use(Path(folder) / f"empty{i}", wait=False))
                warm.append(first_use(None, wait=True))
        cold = first_use(Path(folder) / "cold", wait=True) if cold_compile else None

    def median(runs, key):
        return statistics.median(run[key] for run in runs)

    rows = {"import_pinocchio": statistics.median(pins),
            "import_graspin": statistics.median(graspins),
            "first_result_empty_cache": median(empty, "first_result"),
            "first_evaluation_empty_cache": median(empty, "first_evaluation"),
            "first_result_warm_cache": median(warm, "first_result"),
            "first_evaluation_warm_cache": median(warm, "first_evaluation"),
            "ready_warm_cache": median(warm, "ready")}
    if cold is not None:
        rows["ready_empty_cache"] = cold["ready"]
    anchor = rows["import_pinocchio"]
    ratios = {f"{key}/import_pinocchio": value / anchor for key, value in rows.items()
              if key != "import_pinocchio"}
    return {"seconds": rows, "ratios": ratios, "rounds": rounds}


STARTUP_LABELS = {
    "import_pinocchio": "`import pinocchio` (the anchor)",
    "import_graspin": "`import graspin`",
    "first_result_empty_cache": "first K, empty numba cache: process start to result",
    "first_evaluation_empty_cache": "first K, empty cache: the evaluation alone",
    "first_result_warm_cache": "first K, warm cache: process start to result",
    "first_evaluation_warm_cache": "first K, warm cache: the evaluation alone",
    "ready_warm_cache": "compiled path ready, warm cache (from process start)",
    "ready_empty_cache": "compiled path ready, empty cache (the compile; --cold-compile)",
}


def startup_markdown(startup) -> str:
    lines = ["| startup (fresh processes, medians) | seconds | ratio to `import pinocchio` |",
             "|---|---:|---:|"]
    for key, label in STARTUP_LABELS.items():
        if key in startup["seconds"]:
            ratio = startup["ratios"].get(f"{key}/import_pinocchio", 1.0)
            lines.append(f"| {label} | {startup['seconds'][key]:.3f} | {ratio:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats: seconds, not minutes")
    parser.add_argument("--json", type=Path, help="write the results as JSON here")
    parser.add_argument("--markdown", type=Path, help="write the table as Markdown here")
    parser.add_argument("--batch", type=int, default=None, help="grasps per batch (default 1000)")
    parser.add_argument("--hands", nargs="*", default=list(HANDS), choices=list(HANDS))
    parser.add_argument("--no-startup", action="store_true",
                        help="skip the import and first-use rows (fresh processes)")
    parser.add_argument("--scaling", action="store_true",
                        help="also the scaling table: random hands of 2–5 fingers, an MJCF hand")
    parser.add_argument("--cold-compile", action="store_true",
                        help="also time the kernels' compile with an empty cache (a minute)")
    args = parser.parse_args(argv)
    batch_n = args.batch or (200 if args.quick else 1000)
    results = []
    for name in args.hands:
        print(f"benchmarking {name} ...", file=sys.stderr)
        results.append(bench_hand(name, args.quick, batch_n))
    startup = None
    if not args.no_startup:
        print("timing import and first use (fresh processes) ...", file=sys.stderr)
        startup = startup_rows(args.quick, args.cold_compile)
    scaling = scaling_rows(args.quick, batch_n) if args.scaling else None
    info = machine()
    table = markdown(results, info)
    if scaling is not None:
        table += "\n" + scaling_markdown(scaling)
    if startup is not None:
        table += "\n" + startup_markdown(startup)
    print(table)
    if args.json:
        args.json.write_text(json.dumps({"machine": info, "results": results,
                                         "startup": startup, "scaling": scaling},
                                        indent=2))
    if args.markdown:
        args.markdown.write_text(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
