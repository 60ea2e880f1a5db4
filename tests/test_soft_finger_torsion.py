"""A soft finger's torsion preload: the spin constraint is not integrable (issue 18).

The soft finger transmits a moment τ about the object's normal n and holds n · ω_rel = 0 at the
velocity level (Cutkosky & Wright's soft-finger contact, Section 3; Murray, Li & Sastry). With a
torsion preload K gets an antisymmetric part. The oracle is the quasi-static solver: its force
directions are those of the velocity-level constraint at the displaced state (first derivatives
only), so its central differences check the spin terms of K, antisymmetric part included.
Before the spin terms, graspin's K (and its solver) were symmetric to 1e-17 on these grasps.
"""

from __future__ import annotations

import numpy as np
import pytest
from random_hands import random_case
from test_batch import exact_calls
from test_geometric_stiffness import ALLEGRO_JOINTS, FD_STEP, TOL, tip_contacts

from graspin import (
    Grasp,
    PlanarContact,
    PointContact,
    RollingContact,
    SoftCurvedContact,
    SoftFinger,
    StiffnessEvaluator,
)
from graspin.mechanics.equations import complement
from graspin.mechanics.quasistatic import QuasiStaticSolver

TORSION = 4e-3  # [N·m], the largest internal torsion
MODELS = {
    "rigid": SoftFinger(0.5, 0.01),
    "compliant": SoftFinger(0.5, 0.01, stiffness=[300.0, 300.0, 500.0, 0.05]),
}


def squeeze_with_torsion(grasp: Grasp, squeeze: float, torsion: float) -> np.ndarray:
    """Internal forces: ``squeeze`` [N] along the normals, internal torsions Σ τᵢ nᵢ = 0."""
    f = np.zeros(grasp.nc)
    for s in grasp.slices:
        f[s.start + 2] = -squeeze
    f -= np.linalg.pinv(grasp.G) @ grasp.G @ f
    N = np.column_stack([c.normal for c in grasp.contacts])
    tau = np.linalg.svd(N)[2][-1]  # four normals in 3D: one internal torsion pattern
    tau *= torsion / np.abs(tau).max()
    for s, t in zip(grasp.slices, tau, strict=True):
        f[s.start + 3] = t
    np.testing.assert_allclose(grasp.G @ f, 0.0, atol=1e-12)
    return f


def antisymmetry(K: np.ndarray) -> float:
    return float(np.abs(K - K.T).max() / np.abs(K).max())


def check_against_solver(grasp, forces, external_wrench=None):
    """K against the solver's central differences on the allowed motions D.

    Rigidly blocked motions are left out (the solver cannot move along them), and so are the
    wrench components along them (reactions, which K does not describe). Returns
    (K, Dᵗ K_fd D, Dᵗ K D).
    """
    stiffness = grasp.stiffness(forces, external_wrench=external_wrench)
    D = complement(stiffness.rigid)
    solver = QuasiStaticSolver(grasp, forces, external_wrench=external_wrench)
    fd = D.T @ solver.wrench_jacobian(D, step=FD_STEP * grasp.link_size)
    K = stiffness.K
    assert np.abs(fd - D.T @ K @ D).max() / np.abs(K).max() < TOL
    return K, fd, D.T @ K @ D


@pytest.fixture(scope="module")
def allegro_grasps(allegro):
    q = allegro.configuration(ALLEGRO_JOINTS)
    return {
        name: Grasp(allegro, q, tip_contacts(allegro, q, model), joint_stiffness=1.5)
        for name, model in MODELS.items()
    }


@pytest.mark.parametrize("name", sorted(MODELS))
def test_allegro_torsion_preload_makes_k_non_symmetric_as_the_solver_does(allegro_grasps, name):
    grasp = allegro_grasps[name]
    forces = squeeze_with_torsion(grasp, 3.0, TORSION)
    K, fd, K_D = check_against_solver(grasp, forces)
    # the antisymmetric part is real (1.3e-4 and 1.5e-4 of max |K| here) and the solver's
    assert antisymmetry(K) > 5e-5
    anti_K, anti_fd = K_D - K_D.T, fd - fd.T
    assert np.abs(anti_fd - anti_K).max() < 1e-2 * np.abs(anti_K).max()
    # without torsion everything is symmetric again
    no_torsion = forces.copy()
    for s in grasp.slices:
        no_torsion[s.start + 3] = 0.0
    assert antisymmetry(grasp.stiffness(no_torsion).K) < 1e-12


def test_stability_uses_the_symmetric_part(allegro_grasps):
    grasp = allegro_grasps["compliant"]
    stiffness = grasp.stiffness(squeeze_with_torsion(grasp, 3.0, TORSION))
    Q = stiffness.modes
    sym = 0.5 * (stiffness.K + stiffness.K.T)
    np.testing.assert_allclose(
        np.sort(stiffness.eigenvalues), np.linalg.eigvalsh(Q.T @ sym @ Q), rtol=1e-9, atol=1e-12
    )


def test_trifinger_torsion_under_an_external_load_matches_the_solver(trifinger):
    q = np.tile([0.2, 0.6, -1.3], 3)
    grasp = Grasp(trifinger, q, tip_contacts(trifinger, q, MODELS["compliant"]),
                  joint_stiffness=2.0)  # fmt: skip
    rng = np.random.default_rng(18)
    f = np.zeros(grasp.nc)
    for s in grasp.slices:
        f[s.start : s.start + 4] = [0.2 * rng.normal(), 0.2 * rng.normal(), -2.0, TORSION]
    external = -grasp.G @ f  # the torsions are not internal here: an external moment holds them
    K, fd, K_D = check_against_solver(grasp, f, external)
    assert antisymmetry(K) > 1e-6
    np.testing.assert_allclose(fd - fd.T, K_D - K_D.T, atol=1e-2 * np.abs(K_D - K_D.T).max())


@pytest.mark.filterwarnings("ignore:contact forces lie outside the friction cone")
@pytest.mark.parametrize("seed", [2, 3, 9, 10])
@pytest.mark.parametrize("model", ["soft-finger rigid", "soft-finger compliant"])
def test_random_hands_with_torsion_match_the_solver(seed, model):
    case = random_case(seed, model)
    if case.error is not None:
        pytest.skip(f"hand {seed} gives no grasp: {case.error}")
    grasp, f = case.grasp, np.array(case.forces)
    for s in grasp.slices:
        f[s.start + 3] = 5e-3  # a torsion preload of 5 mN·m on every finger
    external = -grasp.G @ f
    K, fd, K_D = check_against_solver(grasp, f, external)
    assert antisymmetry(K_D) > 1e-7
    np.testing.assert_allclose(fd - fd.T, K_D - K_D.T, atol=1e-2 * np.abs(K_D - K_D.T).max())


def test_the_fast_path_sends_torsion_to_the_exact_path_and_agrees(allegro_grasps, monkeypatch):
    grasp = allegro_grasps["compliant"]
    calls = exact_calls(monkeypatch)
    ev = StiffnessEvaluator.from_grasp(grasp)
    with_torsion = squeeze_with_torsion(grasp, 3.0, TORSION)
    no_torsion = with_torsion.copy()
    for s in grasp.slices:
        no_torsion[s.start + 3] = 0.0
    points = np.array([c.point for c in grasp.contacts])
    normals = np.array([c.normal for c in grasp.contacts])
    out = ev.batch(np.array([grasp.q] * 2), np.array([points] * 2), np.array([normals] * 2),
                   np.array([with_torsion, no_torsion]))  # fmt: skip
    assert calls == [0]  # the torsion-preloaded grasp only
    for g, forces in enumerate([with_torsion, no_torsion]):
        ref = grasp.stiffness(forces)
        np.testing.assert_allclose(out.K[g], ref.K, rtol=1e-9, atol=1e-12 * np.abs(ref.K).max())
    assert antisymmetry(out.K[0]) > 5e-5


TRIFINGER_MODELS = {
    "point rigid": PointContact(0.8),
    "point compliant": PointContact(0.8, stiffness=[2e3, 2e3, 5e3]),
    "soft-finger rigid": SoftFinger(0.8, 0.01),  # 4 rigid rows on 3 joints: motions blocked
    "soft-finger compliant": MODELS["compliant"],
    "planar compliant": PlanarContact(0.8, stiffness=[2e3, 2e3, 5e3, 0.05, 0.05, 0.02]),
    "rolling": RollingContact(0.8, finger_radius=0.01, object_radius=0.05),
    "rolling compliant": RollingContact(0.8, 0.01, 0.05, stiffness=[2e3, 2e3, 5e3]),
    "soft curved": SoftCurvedContact(
        0.8, 0.01, stiffness=[2e3, 2e3, 5e3, 0.05, 0.05, 0.02], object_radius=0.05
    ),
}


@pytest.mark.parametrize("name", sorted(TRIFINGER_MODELS))
def test_every_model_on_trifinger_with_a_preload_matches_the_solver(trifinger, name):
    # every contact model with a squeeze, tangential forces and (where transmitted) moments,
    # held by an external wrench: K on the allowed motions against central differences
    q = np.tile([0.2, 0.6, -1.3], 3)
    model = TRIFINGER_MODELS[name]
    grasp = Grasp(trifinger, q, tip_contacts(trifinger, q, model), joint_stiffness=2.0)
    rng = np.random.default_rng(len(name))
    f = np.zeros(grasp.nc)
    for c, s in zip(grasp.contacts, grasp.slices, strict=True):
        full = np.concatenate([0.2 * rng.normal(size=2), [-2.0], 2e-3 * rng.normal(size=3)])
        f[s] = full[list(c.model.indices)]
    check_against_solver(grasp, f, -grasp.G @ f)
