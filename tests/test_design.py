"""The stiffness design (graspin.design): Kq for a target K, checked against independent references.

References: the grasp stiffness of a known Kq (round trip), central differences of the objective,
scipy.optimize.least_squares and the first-order optimality conditions, the closed form
K = K_f + G Kp Gᵗ of the conservative congruence path, and the rigid and free motions of the
grasp for targets that no Kq reaches.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
from random_hands import random_case

from graspin import (
    Contact,
    ForceLimits,
    Grasp,
    SoftFinger,
    StiffnessTarget,
    compliance_centre,
    design_joint_stiffness,
    select_internal_forces,
)
from graspin.__main__ import main
from graspin.design.cct import cct_applicability, cct_design
from graspin.design.least_squares import LeastSquaresProblem, solve
from graspin.design.stiffness_map import StiffnessMap, Structure
from graspin.design.target import stiffness_about
from graspin.exceptions import InvalidInputError
from graspin.io.grasp_file import default_grasp_path, load_grasp_file
from graspin.mechanics.quasistatic import QuasiStaticSolver

STRUCTURES = ("diagonal", "block", "full")


def relative(A, B) -> float:
    return float(np.abs(np.asarray(A) - np.asarray(B)).max() / np.abs(np.asarray(B)).max())


def known_kq(grasp: Grasp, structure: str, seed: int) -> np.ndarray:
    """A positive-definite Kq of ``structure``, away from the grasp's own (the design's start)."""
    rng = np.random.default_rng([5, seed])
    nv = grasp.hand.nv
    st = Structure.of(structure, grasp)
    k0 = np.diag(grasp.joint_stiffness)
    Kq = np.diag(k0 * rng.uniform(0.7, 1.5, nv))
    if structure != "diagonal":
        A = rng.normal(size=(nv, nv)) * 0.1 * np.sqrt(np.outer(k0, k0))
        Kq = Kq + st.matrix(st.parameters(A @ A.T / nv), nv)
    assert np.linalg.eigvalsh(Kq)[0] > 0
    return Kq


def with_kq(grasp: Grasp, Kq) -> Grasp:
    return Grasp(
        grasp.hand, grasp.q, grasp.contacts, joint_stiffness=Kq, object_origin=grasp.object_origin
    )


# -- round trip --------------------------------------------------------------------------------
@pytest.mark.parametrize("structure", STRUCTURES)
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5, 6, 7])
def test_round_trip_random_hands(seed, structure):
    """Design from the K of a known Kq (with forces) gives a Kq whose K is that K to 1e-8."""
    case = random_case(seed)
    grasp = case.grasp
    target = with_kq(grasp, known_kq(grasp, structure, seed)).stiffness(
        case.forces, external_wrench=case.external_wrench
    )
    design = design_joint_stiffness(
        grasp,
        target.K,
        case.forces,
        external_wrench=case.external_wrench,
        structure=structure,
        method="least_squares",
    )
    assert design.reached, design.summary()
    assert design.unreachable == ()
    # the independent reference: the grasp stiffness assembled for the designed Kq
    assert relative(design.stiffness.K, target.K) <= 1e-8
    assert relative(design.achieved, target.K) <= 1e-8
    assert design.relative_residual <= 1e-8
    assert set(design.block_residuals) == {"translation", "coupling", "rotation"}
    Kq = design.joint_stiffness
    st = Structure.of(structure, grasp)
    assert np.array_equal(Kq, st.matrix(st.parameters(Kq), grasp.hand.nv))  # its structure


# -- gradients -----------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [1, 3, 6])
@pytest.mark.parametrize("structure", STRUCTURES)
def test_gradient_against_central_differences(seed, structure):
    case = random_case(seed)
    grasp = case.grasp
    f = np.array(grasp.contact_forces(case.forces, external_wrench=case.external_wrench))
    st = Structure.of(structure, grasp)
    target = StiffnessTarget.centre(grasp.object_origin + [0, 0, 0.05], [300.0] * 3, [1.0] * 3)
    target = target.about(grasp.object_origin)
    smap = StiffnessMap(grasp, f, np.asarray(target.directions))
    nv = grasp.hand.nv
    k0 = np.diag(grasp.joint_stiffness)
    problem = LeastSquaresProblem(
        smap, st, np.asarray(target.stiffness), np.ones((6, 6)) / 300.0,
        np.full(st.size, -np.inf), np.full(st.size, np.inf), np.sqrt(k0[st.rows] * k0[st.cols]), nv,
    )  # fmt: skip
    theta = st.parameters(known_kq(grasp, structure, seed))
    g = problem.gradient(theta)
    _, Jr = problem.residual_and_jacobian(theta)
    for p in range(0, st.size, max(1, st.size // 12)):
        h = 1e-4 * problem.scale[p]
        e = np.zeros(st.size)
        e[p] = h
        fd = (problem.objective(theta + e) - problem.objective(theta - e)) / (2 * h)
        assert abs(fd - g[p]) <= 1e-6 * np.abs(g).max()
        fd_r = (problem.residual(theta + e) - problem.residual(theta - e)) / (2 * h)
        assert np.abs(fd_r - Jr[:, p]).max() <= 1e-6 * np.abs(Jr).max()


# -- the optimum --------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [1, 3, 4])
def test_bounded_optimum_against_scipy_and_optimality(seed):
    """An unreachable target within tight bounds: the optimum of scipy and the KKT conditions."""
    case = random_case(seed)
    grasp = case.grasp
    f = np.array(grasp.contact_forces(case.forces, external_wrench=case.external_wrench))
    st = Structure.of("diagonal", grasp)
    nv = grasp.hand.nv
    k0 = np.diag(grasp.joint_stiffness)
    K = np.asarray(
        with_kq(grasp, 2.0 * np.diag(k0)).stiffness(f, external_wrench=case.external_wrench).K
    )
    target = StiffnessTarget.full(K + np.diag([50.0, 0, 0, 0, 0, 0.02]))
    smap = StiffnessMap(grasp, f, np.eye(6))
    lo, hi = 0.5 * k0, 1.5 * k0
    W = 1.0 / np.sqrt(np.outer(np.abs(np.diag(K)), np.abs(np.diag(K))))
    problem = LeastSquaresProblem(smap, st, np.asarray(target.stiffness), W, lo, hi, k0, nv)
    ours = solve(problem, k0.copy())
    ref = scipy.optimize.least_squares(
        problem.residual,
        k0.copy(),
        jac=lambda t: problem.residual_and_jacobian(t)[1],
        bounds=(lo, hi),
        x_scale=k0,
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        method="trf",
    )
    assert ours.cost <= ref.cost * (1 + 1e-8)
    assert relative(ours.theta, ref.x) <= 1e-5
    # first-order conditions with bounds: zero gradient on free gains, pointing out at a bound
    g = problem.gradient(ours.theta) * k0
    scale = np.abs(g).max()
    at_lo, at_hi = ours.theta <= lo * (1 + 1e-12), ours.theta >= hi * (1 - 1e-12)
    inside = ~(at_lo | at_hi)
    assert (at_lo | at_hi).any()  # the bounds bind: the target is out of reach
    assert np.all(np.abs(g[inside]) <= 1e-6 * scale)
    assert np.all(g[at_lo] >= -1e-6 * scale) and np.all(g[at_hi] <= 1e-6 * scale)
    # the entry point says the same: not reached, because of the bounds
    design = design_joint_stiffness(
        grasp, target, f, external_wrench=case.external_wrench, bounds=(lo, hi)
    )
    assert not design.reached
    assert all("bounds" in u.reason for u in design.unreachable)
    assert any("K[x,x]" == u.component for u in design.unreachable)
    assert relative(np.diag(design.joint_stiffness), ours.theta) <= 1e-8


# -- the conservative congruence path -------------------------------------------------------
@pytest.fixture(scope="module")
def soft_allegro():
    """The default Allegro grasp with rigid soft-finger contacts: 4 components, 4 joints each."""
    spec = load_grasp_file(default_grasp_path())
    g = spec.grasp
    contacts = [Contact(c.link, c.point, c.normal, SoftFinger(0.5, 0.01)) for c in g.contacts]
    grasp = Grasp(
        g.hand, g.q, contacts, joint_stiffness=g.joint_stiffness, object_origin=g.object_origin
    )
    forces = np.zeros(grasp.nc)
    for (_, s_new), (_, s_old) in zip(grasp.contact_blocks, g.contact_blocks, strict=True):
        forces[s_new][:3] = spec.forces[s_old]  # the point forces, no torsion
    return grasp, forces, spec.external_wrench


def test_cct_closed_form_and_least_squares(soft_allegro):
    grasp, forces, w_ext = soft_allegro
    assert cct_applicability(grasp) is None
    Kq_true = known_kq(grasp, "block", 0)
    target = with_kq(grasp, Kq_true).stiffness(forces, external_wrench=w_ext).K
    exact = design_joint_stiffness(
        grasp, target, forces, external_wrench=w_ext, structure="block", method="cct"
    )
    assert exact.method == "cct" and exact.reached, exact.summary()
    assert relative(exact.stiffness.K, target) <= 1e-8
    # K = K_f + G Kp Gᵗ: the Cartesian springs seen by the object (the CCT's statement)
    f = np.array(grasp.contact_forces(forces, external_wrench=w_ext))
    parts = cct_design(grasp, f, np.eye(6), np.asarray(target), np.ones((6, 6)))
    Kp = parts.Kp
    closed = parts.K_fixed + grasp.G @ Kp @ grasp.G.T
    assert (
        relative(with_kq(grasp, parts.Kq).stiffness(forces, external_wrench=w_ext).K, closed)
        <= 1e-9
    )
    # the least-squares path reaches the same K
    lsq = design_joint_stiffness(
        grasp, target, forces, external_wrench=w_ext, structure="block", method="least_squares"
    )
    assert lsq.reached, lsq.summary()
    assert relative(lsq.stiffness.K, exact.stiffness.K) <= 1e-8
    # auto picks the exact path for blocks without bounds
    auto = design_joint_stiffness(grasp, target, forces, external_wrench=w_ext, structure="block")
    assert auto.method == "cct"


def test_cct_refuses_where_it_does_not_apply(default_grasp):
    reason = cct_applicability(default_grasp)
    assert "3 transmitted contact components and 4 joints" in reason
    with pytest.raises(InvalidInputError, match="does not apply"):
        design_joint_stiffness(default_grasp, np.eye(6), structure="block", method="cct")


# -- targets no Kq reaches -------------------------------------------------------------------------
def test_free_direction_is_named():
    case = random_case(0)  # two fingers with rigid point contacts: a free rotation
    grasp = case.grasp
    design0 = design_joint_stiffness(grasp, np.eye(6))
    free = design0.free
    assert free.shape[1] == 1
    target = StiffnessTarget.directions_of(free, [[5.0]], labels=("spin",))
    design = design_joint_stiffness(grasp, target)
    assert not design.reached
    (miss,) = design.unreachable
    assert miss.component == "K[spin,spin]"
    assert "moves no contact" in miss.reason
    assert miss.target == 5.0 and abs(miss.achieved) <= 1e-9


def test_rigid_direction_is_named():
    case = random_case(0)
    grasp = case.grasp
    rigid = design_joint_stiffness(grasp, np.eye(6)).rigid
    assert rigid.shape[1] >= 1
    target = StiffnessTarget.directions_of(rigid[:, :1], [[100.0]])
    design = design_joint_stiffness(grasp, target)
    assert not design.reached
    assert "rigid contacts block" in design.unreachable[0].reason


# -- targets -------------------------------------------------------------------------------------
def test_compliance_centre_target_closed_form():
    c, origin = np.array([0.1, -0.02, 0.3]), np.array([0.05, 0.01, 0.2])
    target = StiffnessTarget.centre(c, [100.0, 200.0, 300.0], [1.0, 2.0, 3.0]).about(origin)
    K = np.asarray(target.stiffness)
    # a translation δp of the body about O moves c by δp; a rotation δθ moves c by δθ × (c − O)
    # and the wrench about O of a force F at c has the moment (c − O) × F
    r = c - origin
    dtheta = np.array([0.0, 0.0, 1e-3])
    dp_c = np.cross(dtheta, r)
    F = -np.diag([100.0, 200.0, 300.0]) @ dp_c
    M = -np.diag([1.0, 2.0, 3.0]) @ dtheta + np.cross(r, F)
    assert np.allclose(-K @ np.concatenate([np.zeros(3), dtheta]), np.concatenate([F, M]))
    found, coupling = compliance_centre(K, origin)
    assert np.allclose(found, c, atol=1e-12) and coupling <= 1e-12
    assert np.allclose(stiffness_about(K, origin, c), stiffness_about(K, origin, c).T)


def test_bad_inputs(default_grasp):
    with pytest.raises(InvalidInputError, match="structure"):
        design_joint_stiffness(default_grasp, np.eye(6), structure="banded")
    with pytest.raises(InvalidInputError, match="k_min"):
        design_joint_stiffness(default_grasp, np.eye(6), bounds=(2.0, 1.0))
    with pytest.raises(InvalidInputError, match="rotational"):
        StiffnessTarget.centre([0, 0, 0], [1, 1, 1], [1, 0, 1])
    with pytest.raises(InvalidInputError, match="invertible"):
        StiffnessTarget.from_compliance(np.zeros((6, 6)))


# -- grasp file, command, example --------------------------------------------------------------
PEG = Path(__file__).parents[1] / "examples" / "design_peg.toml"


def test_design_command_json_puts_the_compliance_centre_at_the_tip(capsys):
    status = main(["design", str(PEG), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 0 and data["reached"]
    tip = [0.0845667062921, 0.00097274680583, -0.0433970354979]  # the file's centre
    assert np.allclose(data["compliance_centre_after"]["point"], tip, atol=1e-9)
    assert data["compliance_centre_after"]["coupling_left"] <= 1e-9
    assert data["stable_after"] is True
    assert len(data["gains"]) == 16 and data["structure"] == "full"


def test_design_command_text_and_unreached_status(tmp_path, capsys):
    text = PEG.read_text().replace('structure = "full"', 'structure = "diagonal"')
    path = tmp_path / "peg_diagonal.toml"
    path.write_text(text)
    status = main(["design", str(path)])
    out = capsys.readouterr().out
    assert status == 1  # not reached: said in the report and in the status
    assert "target NOT reached (diagonal Kq" in out
    assert "Not reached:" in out and "K[x,x]:" in out
    assert "Compliance centre" in out and "Joint stiffness Kq" in out


def test_design_table_errors(tmp_path):
    base = PEG.read_text().split("[design]")[0]
    cases = {
        "[design]\nstructure = 'full'\n": "exactly one target",
        "[design]\nstiffness = [[1, 2]]\n": "expected 6 rows",
        "[design]\ncentre = [0, 0, 0]\ntranslational = [1, 1, 1]\n": "rotational: missing",
        "[design]\ncompliance = "
        + str(np.eye(6).tolist())
        + "\nstructure = 'banded'\n": "design.structure",
        "[design]\nstiffness = " + str(np.eye(6).tolist()) + "\nspeed = 1\n": "unknown key",
    }
    for table, message in cases.items():
        path = tmp_path / "bad.toml"
        path.write_text(base + table)
        with pytest.raises(InvalidInputError, match=message):
            load_grasp_file(path)


def test_design_table_directions(tmp_path):
    text = PEG.read_text().split("[design]")[0] + (
        "[design]\ndirections = [[1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1]]\n"
        "stiffness = [[200, 0], [0, 0.3]]\nstructure = 'block'\n"
    )
    path = tmp_path / "partial.toml"
    path.write_text(text)
    spec = load_grasp_file(path)
    design = spec.design.run(spec.grasp, spec.forces, spec.external_wrench)
    assert design.reached, design.summary()
    K = np.asarray(design.stiffness.K)
    assert np.allclose(K[np.ix_([0, 5], [0, 5])], [[200, 0], [0, 0.3]], rtol=0, atol=1e-6)
    assert set(design.block_residuals) == {"directions"}


def test_peg_example_claims(tmp_path):
    sys.path.insert(0, str(PEG.parent))
    spec = importlib.util.spec_from_file_location("example_design_peg", PEG.with_suffix(".py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    result = module.main(["--out", str(tmp_path)])
    assert all(result["claims"].values()), result["claims"]
    for name in ("design_peg.png", "design_peg_before.html", "design_peg_after.html"):
        assert (tmp_path / name).stat().st_size > 0, name


def test_forces_chosen_with_the_design(default_grasp):
    """With ForceLimits the forces are the QP's gentlest; the design is made at them."""
    load = np.array([0, 0, -0.4905, 0, 0, 0])
    limits = ForceLimits(min_normal=1.0, friction_scale=0.8)
    chosen = select_internal_forces(default_grasp, load, limits=limits).forces
    target = with_kq(default_grasp, known_kq(default_grasp, "diagonal", 3)).stiffness(
        chosen, external_wrench=load
    )
    design = design_joint_stiffness(default_grasp, target.K, limits, external_wrench=load)
    assert np.allclose(design.forces, chosen, rtol=0, atol=1e-9)
    assert design.reached, design.summary()
    assert relative(design.stiffness.K, target.K) <= 1e-8
    assert design.stiffness.is_stable


def test_designed_peg_grasp_against_the_quasi_static_solver():
    """The nonlinear oracle agrees: the compliance centre is at the peg's tip by a second path.

    Central differences of the quasi-static wrench with the designed Kq give the designed K.
    """
    spec = load_grasp_file(PEG)
    design = spec.design.run(spec.grasp, spec.forces, spec.external_wrench)
    designed = with_kq(spec.grasp, design.joint_stiffness)
    solver = QuasiStaticSolver(designed, spec.forces, external_wrench=spec.external_wrench)
    K = solver.wrench_jacobian()
    assert relative(K, np.asarray(design.stiffness.K)) <= 1e-5
    centre, coupling = compliance_centre(0.5 * (K + K.T), spec.grasp.object_origin)
    assert np.linalg.norm(centre - spec.design.target.point) <= 1e-5 * 0.08
    assert coupling <= 1e-5


def test_design_command_without_a_design_table(capsys):
    status = main(["design", str(default_grasp_path())])
    err = capsys.readouterr().err
    assert status == 2
    assert "no [design] table" in err


def test_zero_weights_leave_components_free():
    """A zero weight frees a component: the achieved K is reported, not divided by the weight."""
    case = random_case(1)
    grasp = case.grasp
    target = with_kq(grasp, known_kq(grasp, "diagonal", 1)).stiffness(
        case.forces, external_wrench=case.external_wrench
    )
    K = np.array(target.K)
    wrong = K.copy()
    wrong[0, 0] += 1e3  # unreachable together with the rest, but weighted 0
    weights = np.ones((6, 6))
    weights[0, 0] = 0.0
    design = design_joint_stiffness(
        grasp, wrong, case.forces, external_wrench=case.external_wrench, weights=weights
    )
    assert design.reached, design.summary()
    assert np.all(np.isfinite(design.achieved))
    assert relative(design.stiffness.K, K) <= 1e-8
    assert abs(design.residual[0, 0] + 1e3) <= 1e-6 * 1e3
