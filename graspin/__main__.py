"""The ``graspin`` command: grasp stiffness from a grasp file, and help to write one.

    graspin stiffness [GRASP.toml] [--json] [-v]   K, its principal directions, rigid/free motions
    graspin hand NAME_OR_PATH                      a hand's links, fingers and joints
    graspin examples                               the bundled example hands (alias: hands)
    graspin batch GRASP.toml CONFIGS -o OUT.npz    K, eigenvalues, verdicts of many configurations

Errors print one line ``graspin: error: ...`` on stderr and exit with status 2 (``-v`` adds the
traceback); warnings print one line each. ``graspin stiffness`` fails (status 2) only when K
itself cannot be computed: an analysis after K that fails (a slip margin, the contact loads, the
critical load factor) is marked in the report with its reason (``"error"`` in its JSON entry,
and the report's ``"errors"`` list), named on stderr by one ``graspin: warning: ... failed:
...`` line, and the status stays 0. A subcommand is a function that adds its arguments
and one that runs it, registered in :data:`COMMANDS`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import signal
import sys
import threading
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspin.exceptions import GraspinError, GraspinWarning
from graspin.fast.evaluator import DEFAULT_CHUNK_SIZE
from graspin.io.grasp_file import default_grasp_path

logger = logging.getLogger("graspin.cli")

#: Labels of K's rows (the wrench W) and columns (the displacement δx).
ROW_LABELS = ("fx", "fy", "fz", "mx", "my", "mz")
COLUMN_LABELS = ("x", "y", "z", "θx", "θy", "θz")
#: Units of K's blocks: ∂force/∂δp, ∂force/∂δθ, ∂moment/∂δp, ∂moment/∂δθ.
BLOCK_UNITS = {
    "force/translation": "N/m",
    "force/rotation": "N/rad",
    "moment/translation": "N·m/m",
    "moment/rotation": "N·m/rad",
}


@dataclass(frozen=True)
class Command:
    """A subcommand: its name, aliases, one-line help, argument setup and what it runs."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    aliases: tuple[str, ...] = ()


# -- graspin stiffness --------------------------------------------------------------------------


def _stiffness_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "grasp_file",
        nargs="?",
        type=Path,
        metavar="GRASP.toml",
        help="grasp file (default: the bundled Allegro hand holding a sphere)",
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.epilog = (
        "Exit status: 0 when K was computed, even if a later analysis (a slip margin, the "
        "contact loads, the critical load factor) failed: the report marks it with its reason "
        "and stderr names it in a "
        "'graspin: warning: ... failed: ...' line; 2 when K itself (or the grasp file) fails."
    )


def _run_stiffness(args: argparse.Namespace) -> int:
    from graspin.io.grasp_file import load_grasp_file

    path = args.grasp_file if args.grasp_file is not None else default_grasp_path()
    logger.info("reading grasp file %s", path)
    spec = load_grasp_file(path)
    result = spec.stiffness()  # K failing is the command failing (status 2)
    margins = slip_margins(spec, result) if spec.forces is not None else None
    if args.json:
        report = stiffness_report(spec, result, margins)
        print(json.dumps(report, indent=2))
        failed = [(e["analysis"], e["error"]) for e in report["errors"]]
    else:
        label = str(path) if args.grasp_file is not None else f"the bundled default ({path.name})"
        print(_stiffness_text(spec, result, label, margins))
        failed = failed_analyses(spec, margins, result)
    for analysis, reason in failed:
        print(f"graspin: warning: {analysis} failed: {reason}", file=sys.stderr)
    return 0


#: The options of the file's force selection that the re-optimising hand keeps.
ACTIVE_LIMITS = ("min_normal", "facets", "friction_scale", "torque_limits")
#: What an analysis of the report may raise and still leave the rest of the report standing.
ANALYSIS_ERRORS = (GraspinError, ArithmeticError, ValueError)


def _reason(exc: BaseException) -> str:
    """One line: the exception's message, with its type unless it is a graspin error."""
    message = " ".join(str(exc).split())
    return message if isinstance(exc, GraspinError) else f"{type(exc).__name__}: {message}"


#: The load directions of the slip margins: (label, wrench direction [N; N·m about O]).
SLIP_DIRECTIONS = (
    ("force +x", (1, 0, 0, 0, 0, 0)),
    ("force -x", (-1, 0, 0, 0, 0, 0)),
    ("force +y", (0, 1, 0, 0, 0, 0)),
    ("force -y", (0, -1, 0, 0, 0, 0)),
    ("force +z", (0, 0, 1, 0, 0, 0)),
    ("force -z", (0, 0, -1, 0, 0, 0)),
    ("moment x", (0, 0, 0, 1, 0, 0)),
    ("moment y", (0, 0, 0, 0, 1, 0)),
    ("moment z", (0, 0, 0, 0, 0, 1)),
)


@dataclass(frozen=True)
class SlipMargin:
    """The extra load along one direction before the first contact slips.

    Attributes:
        label: e.g. "force -z" or "moment x".
        direction: the unit wrench d (6,) added to the external wrench, W₀ + s·d.
        passive: :class:`graspin.SlipResult` of the passive hand, or None when the grasp does
            not resist d (SingularGraspError).
        active: the same for a hand that re-optimises its forces within the QP's limits, None
            when the forces were given (no limits to re-optimise within) or d is not resisted.
        active_resisted: False when the re-optimising analysis found d not resisted.
        passive_error: why the passive analysis failed (one line), None when it did not.
        active_error: the same for the re-optimising one.
    """

    label: str
    direction: np.ndarray
    passive: object | None
    active: object | None
    active_resisted: bool = True
    passive_error: str | None = None
    active_error: str | None = None


def slip_margins(spec, result=None) -> list[SlipMargin]:
    """Passive and re-optimising slip margins of a grasp file's forces along SLIP_DIRECTIONS.

    The passive hand keeps its servo set points (:func:`graspin.passive_slip` at the file's
    forces and external wrench); the re-optimising one (:func:`graspin.active_slip`, only for
    ``method = "qp"``) chooses new forces within the same limits as the file's QP. An analysis
    that fails leaves its result None and its reason in ``passive_error`` or ``active_error``;
    the other directions and hands are still computed.
    """
    from graspin.exceptions import SingularGraspError
    from graspin.forces.slip import active_slip, passive_slip

    margins = []
    for label, d in SLIP_DIRECTIONS:
        d = np.array(d, dtype=float)
        passive, passive_error = None, None
        try:
            passive = passive_slip(
                spec.grasp,
                spec.forces,
                d,
                external_wrench=spec.external_wrench,
                balance_tol=spec.balance_tol,  # the file's, as for K
            )
        except SingularGraspError:
            pass  # "not resisted" is a result, not a failure
        except ANALYSIS_ERRORS as exc:
            passive_error = _reason(exc)
        active, resisted, active_error = None, True, None
        if spec.force_options is not None:
            try:
                limits = {k: v for k, v in spec.force_options.items() if k in ACTIVE_LIMITS}
                active = active_slip(spec.grasp, d, external_wrench=spec.external_wrench, **limits)
            except SingularGraspError:
                resisted = False
            except ANALYSIS_ERRORS as exc:
                active_error = _reason(exc)
        margins.append(SlipMargin(label, d, passive, active, resisted, passive_error, active_error))
    return margins


def critical_load(result) -> tuple[float | None, str | None]:
    """(the critical load factor, None), or (None, why it failed)."""
    try:
        value = float(result.critical_load)
    except ANALYSIS_ERRORS as exc:
        return None, _reason(exc)
    if np.isnan(value):
        return None, "the critical-load eigenproblem has no solution (singular pencil)"
    return value, None


def failed_analyses(spec, margins, result=None) -> list[tuple[str, str]]:
    """(analysis, reason) of each analysis of the report that failed, in report order."""
    out = []
    if spec.forces is not None:
        try:
            contact_loads(spec)
        except ANALYSIS_ERRORS as exc:
            out.append(("contact loads", _reason(exc)))
        if result is not None and critical_load(result)[1] is not None:
            out.append(("critical load factor", critical_load(result)[1]))
    for m in margins or ():
        if m.passive_error is not None:
            out.append((f"slip margin {m.label} (passive hand)", m.passive_error))
        if m.active_error is not None:
            out.append((f"slip margin {m.label} (re-optimising hand)", m.active_error))
    return out


def canonical_basis(B: np.ndarray) -> np.ndarray:
    """An orthonormal basis (6, k) of the span of B (6, k) that does not depend on B itself.

    A subspace of dimension > 1 (rigid or free motions, the eigenvectors of a repeated
    eigenvalue) has no preferred basis, and LAPACK builds return different ones. This one is
    Gram–Schmidt on the projections P e_i of the axes e_i (P = B Bᵗ), taking at each step the
    axis with the largest remaining projection (the first among those within 1e-9 of it): an
    axis-aligned subspace gets axes as its basis.
    """
    B = np.array(B, dtype=float).reshape(6, -1)
    k = B.shape[1]
    if k <= 1:
        return B
    Q, _ = np.linalg.qr(B)
    P = Q @ Q.T
    out = np.zeros((6, 0))
    for _ in range(k):
        rest = P - out @ (out.T @ P)
        size = np.linalg.norm(rest, axis=0)
        i = int(np.argmax(size >= (1 - 1e-9) * size.max()))
        if size[i] <= 1e-12:  # B had dependent columns: its span is smaller than k
            break
        out = np.column_stack([out, rest[:, i] / size[i]])
    return out


def principal_directions(result) -> np.ndarray:
    """``result.modes`` (6, m) with each repeated eigenvalue's eigenvectors made canonical.

    Eigenvalues within 1e-9 of the largest magnitude of each other count as repeated; their
    eigenvectors are replaced by :func:`canonical_basis` of their span (still eigenvectors).
    """
    modes, values = np.array(result.modes, dtype=float), np.asarray(result.eigenvalues)
    if values.size < 2:
        return modes
    tol = 1e-9 * float(np.abs(values).max())
    start = 0
    for j in range(1, values.size + 1):
        if j == values.size or values[j] - values[j - 1] > tol:
            if j - start > 1:
                modes[:, start:j] = canonical_basis(modes[:, start:j])
            start = j
    return modes


def _directions(B: np.ndarray) -> np.ndarray:
    """The columns of a basis B (6, k) as rows, each signed so its largest component is > 0.

    An eigenvector's sign is arbitrary (it varies with the LAPACK build); fixing it keeps the
    output the same everywhere. Components equal in magnitude up to rounding (1e-9 relative,
    e.g. ±1/√2) are a tie, and the first of them decides, not the rounding.
    """
    rows = np.array(B.T, dtype=float).reshape(-1, 6)
    size = np.abs(rows)
    largest = np.argmax(size >= (1 - 1e-9) * size.max(axis=1, initial=0.0)[:, None], axis=1)
    signs = np.sign(rows[np.arange(len(rows)), largest])
    return rows * np.where(signs == 0, 1.0, signs)[:, None] + 0.0  # + 0.0: no −0.0


def _finite_or_string(x: float):
    # JSON has no infinity: inf is written as the string "inf" (and NaN as null).
    if np.isnan(x):
        return None
    if np.isinf(x):
        return "inf" if x > 0 else "-inf"
    return float(x)


def contact_loads(spec) -> list[tuple[float, float]]:
    """(pressing normal force f_n [N], used fraction of friction α) of each contact."""
    from graspin.contacts.friction import friction_used

    loads = []
    for c, s in zip(spec.grasp.contacts, spec.grasp.slices, strict=True):
        lam = np.asarray(spec.forces[s])
        f_n = -float(lam[list(c.model.indices).index(2)])  # n component: −f_n (pressing)
        loads.append((f_n, friction_used(c.model, lam)))
    return loads


def _force_origin(spec) -> dict:
    if spec.forces is None:
        return {"method": "none"}
    if spec.internal_forces is None:
        return {"method": "given"}
    sel, options = spec.internal_forces, spec.force_options
    torque_limits = options["torque_limits"]
    return {
        "method": "qp",
        "objective": options["objective"],
        "status": sel.status,
        "iterations": int(sel.iterations),
        "min_normal": options["min_normal"],
        "facets": options["facets"],
        "friction_scale": options["friction_scale"],
        "torque_limits": (
            torque_limits
            if torque_limits is None or isinstance(torque_limits, str)
            else np.asarray(torque_limits).tolist()
        ),
        "equilibrium_residual": float(sel.equilibrium_residual),
    }


def _slip_json(slip) -> dict:
    return {
        "load": _finite_or_string(slip.load),
        "contact": slip.contact,
        "link": None,
        "event": slip.event,
        "limit": slip.limit,
        "tied_contacts": list(slip.tied_contacts),
    }


def _margins_json(spec, margins) -> list[dict] | None:
    if margins is None:
        return None
    out = []
    for m in margins:
        if m.passive_error is not None:
            passive = {"error": m.passive_error}
        else:
            passive = "not resisted" if m.passive is None else _slip_json(m.passive)
        if m.passive is not None and m.passive.contact is not None:
            passive["link"] = spec.grasp.contacts[m.passive.contact].link
        if spec.force_options is None:
            active = None
        elif m.active_error is not None:
            active = {"error": m.active_error}
        elif not m.active_resisted:
            active = "not resisted"
        else:
            active = _slip_json(m.active)
            if m.active.contact is not None:
                active["link"] = spec.grasp.contacts[m.active.contact].link
        out.append(
            {"direction": m.label, "wrench": m.direction.tolist(), "passive": passive,
             "active": active}
        )  # fmt: skip
    return out


def stiffness_report(spec, result, margins=None) -> dict:
    """The results of ``graspin stiffness`` as JSON-ready data (see the README, "CLI").

    Matrices are nested lists by rows; bases (``modes``, ``rigid``, ``free``) are lists of
    6-vectors, one per direction, each signed so that its largest component is positive (a
    basis of several directions, and the eigenvectors of a repeated eigenvalue, being
    :func:`canonical_basis` of their span, the same whatever the LAPACK build);
    ``critical_load`` is a number, "inf", or null without forces (``{"error": ...}`` when it
    failed). With forces,
    ``force_origin`` says where they come from (given, or the QP's objective, status and
    iterations), ``contact_loads`` gives each contact's normal force and α, and
    ``slip_margins`` (from :func:`slip_margins`) the extra load along each direction before a
    contact slips: ``{"load", "contact", "link", "event", "limit"}`` for the passive hand and
    the re-optimising one (null when the forces were given), or "not resisted";
    ``tied_contacts`` lists every contact at its limit at that load (the first is ``contact``).
    An analysis that failed is ``{"error": "..."}`` in its place, and ``errors`` lists every
    failed analysis as ``{"analysis", "error"}`` (empty when none failed).
    """
    grasp = spec.grasp
    if margins is None and spec.forces is not None:
        margins = slip_margins(spec, result)
    loads, loads_error = None, None
    if spec.forces is not None:
        try:
            loads = contact_loads(spec)
        except ANALYSIS_ERRORS as exc:
            loads_error = _reason(exc)
    return {
        "file": str(spec.path) if spec.path is not None else None,
        "hand": str(grasp.hand.path),
        "contacts": [
            {"link": c.link, "model": type(c.model).__name__, "mu": c.model.mu}
            for c in grasp.contacts
        ],
        "nc": grasp.nc,
        "object_origin": grasp.object_origin.tolist(),
        "rows": list(ROW_LABELS),
        "columns": list(COLUMN_LABELS),
        "units": BLOCK_UNITS,
        "K": result.K.tolist(),
        "K_structural": result.K_structural.tolist(),
        "K_geometric": result.K_geometric.tolist(),
        "eigenvalues": result.eigenvalues.tolist(),
        "modes": _directions(principal_directions(result)).tolist(),
        "rigid": _directions(canonical_basis(result.rigid)).tolist(),
        "free": _directions(canonical_basis(result.free)).tolist(),
        "forces": None if spec.forces is None else spec.forces.tolist(),
        "external_wrench": (
            None if spec.external_wrench is None else spec.external_wrench.tolist()
        ),
        "is_stable": result.is_stable,
        "unstable_modes": _directions(canonical_basis(result.unstable_modes)).tolist(),
        "critical_load": (
            None
            if spec.forces is None
            else {"error": critical_load(result)[1]}
            if critical_load(result)[1] is not None
            else _finite_or_string(critical_load(result)[0])
        ),
        "object": None if spec.object is None else _object_json(spec.object),
        "force_origin": _force_origin(spec),
        "contact_loads": (
            {"error": loads_error}
            if loads_error is not None
            else None
            if loads is None
            else [
                {"link": c.link, "normal_force": f_n, "alpha": _finite_or_string(alpha)}
                for c, (f_n, alpha) in zip(grasp.contacts, loads, strict=True)
            ]
        ),
        "slip_margins": _margins_json(spec, margins),
        "errors": [
            {"analysis": analysis, "error": reason}
            for analysis, reason in failed_analyses(spec, margins, result)
        ],
    }


def _object_json(shape) -> dict:
    return {"shape": type(shape).__name__, "pose": np.asarray(shape.pose).tolist()}


def _matrix_text(M: np.ndarray, rows: Sequence[str], columns: Sequence[str]) -> list[str]:
    lines = ["      " + "".join(f"{c:>12}" for c in columns)]
    for label, row in zip(rows, M, strict=True):
        lines.append(f"  {label:<4}" + "".join(f"{x:>12.5g}" for x in row))
    return lines


def _vector_text(v: np.ndarray, spec: str = "+.4f") -> str:
    return "[" + " ".join(format(x, spec) for x in v) + "]"


def _basis_text(name: str, B: np.ndarray, meaning: str) -> list[str]:
    if B.shape[1] == 0:
        return [f"{name}: none"]
    lines = [f"{name} ({B.shape[1]}, {meaning}), as [x y z θx θy θz]:"]
    lines += [f"  {_vector_text(v)}" for v in _directions(canonical_basis(B))]
    return lines


def _forces_text(spec) -> list[str]:
    if spec.forces is None:
        return ["contact forces: none (structural stiffness)"]
    origin = _force_origin(spec)
    if origin["method"] == "given":
        line = f"contact forces: given, |f| = {np.linalg.norm(spec.forces):.4g} N"
    else:
        limits = origin["torque_limits"]
        limits = "none" if limits is None else "URDF" if limits == "urdf" else "given"
        line = (
            f"contact forces: QP {origin['objective']} ({origin['status']}, "
            f"{origin['iterations']} iterations), min f_n {origin['min_normal']:g} N, "
            f"{origin['friction_scale']:g}·mu, torque limits {limits}"
        )
    out = [line]
    if spec.external_wrench is not None:
        out.append(
            "  external wrench (applied by the world) "
            f"{_vector_text(spec.external_wrench, '.4g')} N, N·m"
        )
    try:
        loads = contact_loads(spec)
    except ANALYSIS_ERRORS as exc:
        return [*out, f"  contact loads: failed: {_reason(exc)}"]
    for i, (c, (f_n, alpha)) in enumerate(zip(spec.grasp.contacts, loads)):
        out.append(f"  contact {i} {c.link:<16} f_n {f_n:7.3f} N   used friction α {alpha:.3f}")
    return out


def _margins_text(spec, margins) -> list[str]:
    active = spec.force_options is not None
    out = [
        "",
        "slip margins: extra load at O before the first contact slips [N, N·m]",
        "  load        passive hand (contact, event)"
        + ("      re-optimising hand" if active else ""),
    ]
    failures = []
    for m in margins:
        if m.passive_error is not None:
            passive = "failed (below)"
            failures.append(f"  {m.label}, passive hand: {m.passive_error}")
        elif m.passive is None:
            passive = "not resisted"
        elif m.passive.contact is None:
            passive = "inf"
        else:
            passive = f"{m.passive.load:<8.4g} ({m.passive.contact}, {m.passive.event})"
        line = f"  {m.label:<10}  {passive:<32}"
        if active:
            if m.active_error is not None:
                line += "  failed (below)"
                failures.append(f"  {m.label}, re-optimising hand: {m.active_error}")
            elif not m.active_resisted:
                line += "  not resisted"
            elif m.active.contact is None:
                line += f"  {m.active.load:<8.4g} ({m.active.limit or 'no limit'})"
            else:
                line += f"  {m.active.load:<8.4g} ({m.active.contact}, {m.active.event})"
        out.append(line.rstrip())
    if failures:
        out += ["slip margins that failed (the others above are unaffected):", *failures]
    return out


def _stiffness_text(spec, result, label: str, margins=None) -> str:
    grasp = spec.grasp
    models = sorted({type(c.model).__name__ for c in grasp.contacts})
    found = "" if spec.object is None else f" found on a {type(spec.object).__name__.lower()}"
    out = [
        f"grasp: {label}",
        f"hand: {grasp.hand.path.name} ({grasp.hand.nv} joints), {len(grasp.contacts)} contacts"
        f"{found} ({', '.join(models)}), {grasp.nc} force components",
        f"object origin O: {np.array2string(grasp.object_origin, precision=5)} m",
        *_forces_text(spec),
        "",
        "grasp stiffness K = -∂W/∂δx about O",
        "  W = [force; moment] the hand applies to the object, δx = [δp; δθ] its displacement",
        "  units: " + ", ".join(f"{block} {unit}" for block, unit in BLOCK_UNITS.items()),
    ]
    out += _matrix_text(result.K, ROW_LABELS, COLUMN_LABELS)
    out += [
        "",
        "principal stiffnesses (eigenvalues of sym(K) on the resisted motions, mixed units)",
        "and their directions [x y z θx θy θz]:",
    ]
    modes = _directions(principal_directions(result))
    for value, mode in zip(result.eigenvalues, modes, strict=True):
        out.append(f"  {value:>12.5g}  {_vector_text(mode)}")
    if result.eigenvalues.size == 0:
        out.append("  none: no object motion is resisted elastically")
    out.append("")
    out += _basis_text("rigid directions", result.rigid, "blocked by rigid contacts")
    out += _basis_text("free directions", result.free, "moving no contact, zero stiffness")
    out.append("")
    ks, kg = np.linalg.norm(result.K_structural), np.linalg.norm(result.K_geometric)
    out.append(
        f"structural vs geometric: |K_structural| = {ks:.5g}, |K_geometric| = {kg:.5g} "
        f"(Frobenius norms, ratio {kg / ks if ks > 0 else np.inf:.3g})"
    )
    out.append("  diagonal of K_structural: " + _vector_text(np.diag(result.K_structural), ".5g"))
    out.append("  diagonal of K_geometric:  " + _vector_text(np.diag(result.K_geometric), ".5g"))
    verdict = "stable" if result.is_stable else "NOT stable"
    detail = (
        f"K positive definite on the {result.modes.shape[1]} resisted motions"
        if result.is_stable
        else f"{result.unstable_modes.shape[1]} motion(s) of negative stiffness"
    )
    out.append(f"stability: {verdict} ({detail})")
    if spec.forces is not None:
        value, error = critical_load(result)
        out.append(
            f"critical load factor: failed: {error}"
            if error is not None
            else f"critical load factor: {value:.5g} (scaling the contact forces "
            "by this makes the grasp lose stability)"
        )
        out += _margins_text(spec, margins if margins is not None else slip_margins(spec))
    return "\n".join(out)


# -- graspin hand -------------------------------------------------------------------------------


def _hand_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "hand",
        metavar="NAME_OR_PATH",
        help="an example hand name, or a URDF, MJCF or Pinocchio model archive (.xml) file",
    )
    parser.add_argument(
        "--geometry",
        type=Path,
        metavar="G.xml",
        help="the Pinocchio geometry archive of a hand given as a model archive",
    )


def _run_hand(args: argparse.Namespace) -> int:
    from graspin.hands.hand import Hand

    hand = Hand.load(args.hand, geometry=args.geometry)
    model = hand.model
    print(f"hand: {hand.path}")
    print(f"nq = {hand.nq}, nv = {hand.nv}")
    print(f"links ({len(hand.links)}):")
    for link in hand.links:
        print(f"  {link}")
    print(f"fingers ({len(hand.fingers)}):")
    for finger in hand.fingers:
        print(f"  {finger.name}: tip {finger.tip}, joints {', '.join(finger.joints)}")
    print("joints (name, type, axis in the joint's frame, q index, limits [rad or m]):")
    for name in hand.joint_names:
        joint = model.joints[hand.joint_id(name)]
        idx, kind = joint.idx_q, hand.joint_type(name)
        axis = " ".join(f"{x:g}" for x in np.round(hand.joint_axis(name), 12) + 0.0)
        if joint.nq == 1:
            lower, upper = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
            limits = f"[{lower:.4g}, {upper:.4g}]"
        else:  # a continuous joint: q holds (cos θ, sin θ)
            limits = "(cos, sin), unlimited"
        print(f"  {name:<16} {kind:<10} [{axis}]  q[{idx}]  {limits}")
    print('effort limits (torque_limits = "urdf") [N·m or N]:')
    for name, effort in zip(hand.joint_names, hand.effort_limits):
        print(f"  {name:<16} {effort:.4g}")
    return 0


# -- graspin examples ---------------------------------------------------------------------------


def _examples_arguments(parser: argparse.ArgumentParser) -> None:
    pass


def _run_examples(args: argparse.Namespace) -> int:
    from graspin.hands.catalog import example_hands

    for name in example_hands():
        print(name)
    return 0


# -- graspin batch ------------------------------------------------------------------------------


def _batch_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = (
        "The first run after installing compiles graspin's kernel (about half a minute on two "
        "cores); later runs load it from the cache."
    )
    parser.add_argument(
        "grasp_file",
        type=Path,
        metavar="GRASP.toml",
        help="grasp file: the hand, the contacts and the joint stiffness",
    )
    parser.add_argument(
        "configs",
        type=Path,
        metavar="CONFIGS",
        help=".npz (q, optional points, normals, forces, ...) or .csv (one q "
        "per row, optional header of joint names)",
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="OUT.npz",
        help="K, K_structural, eigenvalues, n_rigid, n_free, is_stable, q",
    )
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument(
        "--chunk-size", type=int, default=DEFAULT_CHUNK_SIZE, help="grasps per chunk"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.add_argument(
        "--structural",
        action="store_true",
        help="the structural stiffness (zero contact force) although the grasp file has "
        "[forces] (which hold at its own q only); without it such a file is refused unless "
        "CONFIGS gives forces",
    )
    parser.add_argument(
        "-f", "--force", action="store_true", help="replace OUT.npz if it exists"
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue a killed run for OUT.npz from its last checkpoint (same grasp file and "
        "CONFIGS), instead of starting afresh",
    )


def _run_batch(args: argparse.Namespace) -> int:
    from graspin.fast.evaluator import batch_output_path, run_batch_file

    # the kernel's first-use compile, a resumed run and removed leftovers of killed runs are
    # announced on stderr (-v logs them too)
    announce = logging.StreamHandler(sys.stderr)
    announce.setFormatter(logging.Formatter("graspin: %(message)s"))
    logs = [logging.getLogger("graspin.fast._cache"), logging.getLogger("graspin.fast.evaluator")]
    if not args.verbose:
        for log in logs:
            log.addHandler(announce)
            log.setLevel(logging.INFO)
    try:
        n = run_batch_file(
            args.grasp_file,
            args.configs,
            args.output,
            chunk_size=args.chunk_size,
            n_jobs=args.jobs,
            progress=not args.no_progress,
            structural=args.structural,
            overwrite=args.force,
            resume=args.resume,
        )
    finally:
        for log in logs:
            log.removeHandler(announce)
            log.setLevel(logging.NOTSET)
    print(f"{n} grasps: stiffness written to {batch_output_path(args.output)}")
    return 0


#: The subcommands, in the order ``graspin --help`` lists them.
COMMANDS: list[Command] = [
    Command(
        "stiffness",
        "grasp stiffness K of a grasp file (default: the bundled Allegro grasp)",
        _stiffness_arguments,
        _run_stiffness,
    ),
    Command(
        "hand",
        "list a hand's links, fingers and joints (to help write grasp files)",
        _hand_arguments,
        _run_hand,
    ),
    Command(
        "examples",
        "list the bundled example hands",
        _examples_arguments,
        _run_examples,
        aliases=("hands",),
    ),
    Command(
        "batch",
        "stiffness of many configurations of a grasp file (.npz or .csv in, .npz out)",
        _batch_arguments,
        _run_batch,
    ),
]


# -- entry point --------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :data:`COMMANDS`."""
    from graspin import __version__

    parser = argparse.ArgumentParser(
        prog="graspin",
        description="Grasp stiffness of multi-finger hands described by URDF (Cutkosky & Wright).",
    )
    parser.add_argument("--version", action="version", version=f"graspin {__version__}")
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="log more (-vv: debug) and show tracebacks of errors",
    )
    # Repeated on each subcommand so that `graspin stiffness -v` works too; SUPPRESS keeps the
    # main parser's count when the subcommand is not given -v.
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=argparse.SUPPRESS,
        help="log more (-vv: debug) and show tracebacks of errors",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        p = sub.add_parser(
            command.name,
            aliases=list(command.aliases),
            help=command.help,
            description=command.help,
            parents=[common],
        )
        command.add_arguments(p)
        p.set_defaults(run=command.run)
    return parser


class _WarningPrinter:
    """Print each distinct GraspinWarning once, as one line on stderr."""

    def __init__(self):
        self.seen: set[str] = set()

    def __call__(self, message, category, filename, lineno, file=None, line=None):
        text = str(message)
        if text in self.seen:
            return
        self.seen.add(text)
        kind = "warning" if issubclass(category, GraspinWarning) else category.__name__
        print(f"graspin: {kind}: {text}", file=sys.stderr)


def _configure_logging(verbose: int | None) -> None:
    """Log graspin's messages to stderr at INFO (-v) or DEBUG (-vv); None: undo.

    Without -v nothing is logged: a root NullHandler keeps libraries' unhandled log records
    (yourdfpy reports parse errors that way) from reaching stderr through logging.lastResort,
    so that an error stays one line.
    """
    logger, root = logging.getLogger("graspin"), logging.getLogger()
    for owner in (logger, root):
        for handler in list(owner.handlers):
            if getattr(handler, "_graspin_cli", False):
                owner.removeHandler(handler)
    if verbose is None:
        return
    quiet = logging.NullHandler()
    quiet._graspin_cli = True
    root.addHandler(quiet)
    if verbose <= 0:
        return
    handler = logging.StreamHandler(sys.stderr)
    handler._graspin_cli = True
    handler.setFormatter(logging.Formatter("graspin: %(levelname)s: %(name)s: %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG if verbose >= 2 else logging.INFO)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``graspin`` command with ``argv`` (default: ``sys.argv[1:]``); return its status.

    Returns:
        0 on success, 2 when a graspin error or a file error stopped the command.
    """
    args = build_parser().parse_args(argv)
    verbose = args.verbose
    _configure_logging(verbose)
    with warnings.catch_warnings(), _terminate_as_exit():
        warnings.simplefilter("always", GraspinWarning)
        warnings.showwarning = _WarningPrinter()
        try:
            return args.run(args)
        except (GraspinError, OSError) as exc:
            if verbose:
                traceback.print_exc(file=sys.stderr)
            message = " ".join(str(exc).split())  # one line, whatever the message holds
            print(f"graspin: error: {message}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            # the commands clean up on the way out (worker processes, partial files)
            if verbose:
                traceback.print_exc(file=sys.stderr)
            print("graspin: interrupted", file=sys.stderr)
            return 130
        finally:
            _configure_logging(None)


@contextlib.contextmanager
def _terminate_as_exit():
    """SIGTERM ends the command as SystemExit(143), so that its cleanup code runs.

    Only in the main thread, where Python runs signal handlers; the previous handler is
    restored afterwards.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
