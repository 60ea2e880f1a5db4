"""A long batch with QP-selected forces: throughput and peak memory for up to 10⁶ grasps.

    python benchmarks/million.py [--n 1000000] [--block 65536] [--chunk-size 4096] [--jobs 2]
                                 [--json out.json]

The bundled default grasp (the Allegro hand holding a 50 g ball, ``[forces] method = "qp"``:
min_normal 1 N, 80 % of the friction, the URDF's torque limits) at N configurations near its
own (uniform ±0.03 rad per joint, the contacts riding on the links): for each one
``StiffnessEvaluator.batch(..., forces=limits, external_wrenches=weight)`` selects the forces by
QP and evaluates K with its analysis, as ``graspin batch`` does for such a grasp file. The
configurations are drawn block by block and only counts are kept, so memory stays bounded
whatever N is (peak resident memory, ``resource.getrusage``, of this process and of the worker
processes, is printed).

The throughput is also given as a ratio to an anchor measured in the same run: DAQP's own
``daqp.solve`` on 256 prebuilt QPs of the same grasps, one after another on one core
(:func:`run.batch_daqp_anchor`, the solver the batch calls), timed before and after the long
run (the machine is shared; its speed drifts).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from graspin.exceptions import GraspinError, GraspinWarning
from graspin.fast.evaluator import StiffnessEvaluator
from graspin.fast.forces import FORCE_STATUS
from graspin.forces.selection import build_internal_force_qp, solve_internal_force_qp
from graspin.grasp import Grasp
from graspin.io.grasp_file import default_grasp_path, load_grasp_file

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import batch_daqp_anchor  # noqa: E402

SPREAD = 0.03  # [rad] per joint around the grasp file's q


def anchor_problems(spec, evaluator, limits, count, rng):
    """QPs of ``count`` configurations like the run's that have forces, built per grasp."""
    grasp, problems = spec.grasp, []
    while len(problems) < count:
        q = grasp.q + SPREAD * rng.uniform(-1.0, 1.0, grasp.hand.nq)
        single = Grasp(
            grasp.hand,
            q,
            evaluator._attached_contacts(q),
            joint_stiffness=grasp.joint_stiffness,
            object_origin=grasp.object_origin,
        )
        try:
            problem = build_internal_force_qp(single, spec.external_wrench, limits=limits)
            solve_internal_force_qp(single, problem)
        except GraspinError:
            continue
        problems.append(problem)
    return problems


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="grasps (default 10⁶)")
    parser.add_argument("--block", type=int, default=65536, help="configurations drawn at once")
    parser.add_argument("--chunk-size", type=int, default=4096, help="grasps per chunk")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, help="write the numbers as JSON here")
    args = parser.parse_args(argv)

    spec = load_grasp_file(default_grasp_path())
    grasp = spec.grasp
    limits = spec.internal_forces.problem.limits
    evaluator = StiffnessEvaluator.from_grasp(grasp)
    rng = np.random.default_rng(args.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraspinWarning)
        problems = anchor_problems(spec, evaluator, limits, 256, rng)
    anchor = batch_daqp_anchor(problems)
    anchors = [min(anchor() for _ in range(3)) / len(problems)]

    counts = np.zeros(len(FORCE_STATUS), dtype=np.int64)
    stable = 0
    start = time.perf_counter()
    done = 0
    with warnings.catch_warnings():
        # riding contacts may turn their normals inward or slip at some configurations: the
        # batch warns once per block; the run counts statuses instead
        warnings.simplefilter("ignore", GraspinWarning)
        while done < args.n:
            m = min(args.block, args.n - done)
            qs = grasp.q + SPREAD * rng.uniform(-1.0, 1.0, (m, grasp.hand.nq))
            wrenches = np.broadcast_to(spec.external_wrench, (m, 6))
            for _, part in evaluator.iter_batch(
                qs,
                forces=limits,
                external_wrenches=wrenches,
                chunk_size=args.chunk_size,
                n_jobs=args.jobs,
            ):
                counts += np.bincount(part.force_status, minlength=len(FORCE_STATUS))
                stable += int(part.is_stable.sum())
            done += m
            elapsed = time.perf_counter() - start
            print(
                f"{done} grasps, {elapsed:.1f} s, {elapsed / done * 1e6:.1f} µs per grasp",
                file=sys.stderr,
            )
    seconds = time.perf_counter() - start
    anchors.append(min(anchor() for _ in range(3)) / len(problems))
    per_grasp = seconds / args.n
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux → MiB
    workers = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    result = {
        "n": args.n,
        "seconds": seconds,
        "grasps_per_second": args.n / seconds,
        "us_per_grasp": per_grasp * 1e6,
        "anchor_us_per_qp": [a * 1e6 for a in anchors],
        "ratio_to_anchor": per_grasp / statistics.mean(anchors),
        "status": dict(zip(FORCE_STATUS, counts.tolist(), strict=True)),
        "stable": stable,
        "peak_rss_mib": {"main": own, "largest_worker": workers},
        "jobs": args.jobs,
        "chunk_size": args.chunk_size,
        "block": args.block,
    }
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
