"""Grasp files: the TOML format, its errors, and the bundled default grasp."""

from __future__ import annotations

import importlib.util
import math
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from graspin.__main__ import default_grasp_path
from graspin.contacts.models import (
    PlanarContact,
    PointContact,
    RollingContact,
    SoftCurvedContact,
    SoftFinger,
)
from graspin.exceptions import (
    ContactGapError,
    GraspFileError,
    GraspinWarning,
    InfeasibleError,
    InvalidInputError,
    UnbalancedForcesError,
    UnknownNameError,
    URDFError,
)
from graspin.hands.catalog import example_hand_path
from graspin.io.grasp_file import grasp_from_dict, load_grasp_file

ROOT = Path(__file__).resolve().parents[1]

# Cutkosky & Wright's two planar fingers (urdf/cutkosky_two_finger.urdf): w = 0.05 m, r_f = 0.03 m.
W, RF = 0.05, 0.03
K_A, K_B, K_C = 1000.0, 500.0, 2.0  # [N/m, N/m, N·m/rad]

JOINT_STIFFNESS_TABLE = (
    f"joint_stiffness = {{ left_a = {K_A}, left_b = {K_B}, left_c = {K_C}, "
    f"right_a = {K_A}, right_b = {K_B}, right_c = {K_C} }}"
)


def two_file(joint_stiffness: str = JOINT_STIFFNESS_TABLE, extra: str = "") -> str:
    """A grasp file for the two-finger hand at q = 0: point contacts at x = ∓w/2, normals ∓x."""
    return f"""hand = "cutkosky_two_finger"
{joint_stiffness}
{extra}

[[contacts]]
link = "left_tip"
point = [{-W / 2}, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]
model = {{ type = "point", mu = 0.5 }}

[[contacts]]
link = "right_tip"
point = [{W / 2}, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]
model = {{ type = "point", mu = 0.5 }}
"""


TWO_FILE = two_file()


def write(tmp_path: Path, text: str, name: str = "grasp.toml") -> Path:
    """Write ``text`` to ``tmp_path / name`` and return the path."""
    path = tmp_path / name
    path.write_text(text)
    return path


def two_structural_K() -> np.ndarray:
    """The two-finger hand's structural K about the contacts' midpoint, derived by hand.

    Each finger is a spring k_a along x and, along y, joint b in series with joint c seen at the
    tip's lever arm r_f: k_y = 1/(1/k_b + r_f²/k_c). The contacts at x = ∓w/2 give
    K = diag(2k_a, 2k_y, 0, 0, 0, 2k_y (w/2)²); z and θy are blocked rigidly and θx is free,
    so K is zero along them.
    """
    k_y = 1.0 / (1.0 / K_B + RF**2 / K_C)
    return np.diag([2 * K_A, 2 * k_y, 0.0, 0.0, 0.0, 2 * k_y * (W / 2) ** 2])


# -- the format ---------------------------------------------------------------------------------


def test_two_finger_file_gives_the_closed_form_structural_stiffness(tmp_path):
    spec = load_grasp_file(write(tmp_path, TWO_FILE))
    assert spec.forces is None and spec.external_wrench is None
    assert spec.path == tmp_path / "grasp.toml"
    np.testing.assert_allclose(spec.grasp.object_origin, [0, 0, 0], atol=1e-15)
    result = spec.stiffness()
    np.testing.assert_allclose(result.K, two_structural_K(), rtol=1e-9, atol=1e-9)
    # rigid: z and θy; free: θx (rotation about the line through the two contacts)
    rigid = result.rigid @ result.rigid.T
    np.testing.assert_allclose(rigid, np.diag([0, 0, 1, 0, 1, 0.0]), atol=1e-9)
    np.testing.assert_allclose(
        result.free @ result.free.T, np.diag([0, 0, 0, 1, 0, 0.0]), atol=1e-9
    )


def test_joint_stiffness_and_configuration_forms_agree(tmp_path):
    by_name = load_grasp_file(write(tmp_path, TWO_FILE, "a.toml")).grasp
    listed = two_file(
        f"joint_stiffness = {[K_A, K_B, K_C, K_A, K_B, K_C]}", "q = [0, 0, 0, 0, 0, 0]"
    )
    listed = load_grasp_file(write(tmp_path, listed, "b.toml")).grasp
    np.testing.assert_array_equal(by_name.joint_stiffness, listed.joint_stiffness)
    np.testing.assert_array_equal(by_name.joint_stiffness, np.diag([K_A, K_B, K_C] * 2))
    np.testing.assert_array_equal(by_name.q, listed.q)
    scalar = two_file("joint_stiffness = 7.5", "[q]\nleft_c = 0.1")
    grasp = load_grasp_file(write(tmp_path, scalar, "c.toml")).grasp
    np.testing.assert_array_equal(grasp.joint_stiffness, 7.5 * np.eye(6))
    expected_q = grasp.hand.neutral()
    expected_q[grasp.hand.model.joints[grasp.hand.joint_id("left_c")].idx_q] = 0.1
    np.testing.assert_array_equal(grasp.q, expected_q)


def test_a_relative_urdf_path_is_read_from_the_files_folder(tmp_path, monkeypatch):
    sub = tmp_path / "grasps"
    sub.mkdir()
    shutil.copy(example_hand_path("cutkosky_two_finger"), sub / "two.urdf")
    path = write(sub, TWO_FILE.replace('"cutkosky_two_finger"', '"two.urdf"'))
    monkeypatch.chdir(tmp_path)  # the path must not be taken relative to the working directory
    spec = load_grasp_file(path)
    assert spec.grasp.hand.path == sub / "two.urdf"
    np.testing.assert_allclose(spec.stiffness().K, two_structural_K(), rtol=1e-9, atol=1e-9)


def test_models_tangents_tips_origin_and_forces_are_read(tmp_path):
    text = TWO_FILE.replace(
        'model = { type = "point", mu = 0.5 }',
        'model = { type = "soft_finger", mu = 0.4, torsion_mu = 0.002, stiffness = [1e4, 1e4, '
        "2e4, 1.5] }\ntangent = [0.0, 0.0, 1.0]",
        1,
    ).replace(
        'model = { type = "point", mu = 0.5 }',
        'model = { type = "planar", mu = 0.3, stiffness = 5e3 }',
    )
    text = 'tips = ["left_tip", "right_tip"]\nobject_origin = [0.0, 0.01, 0.0]\n' + text
    text += "\n[forces]\nvalues = [0, 0, -2, 0,  0, 0, -2, 0, 0, 0]\n"
    spec = load_grasp_file(write(tmp_path, text))
    left, right = spec.grasp.contacts
    assert isinstance(left.model, SoftFinger) and isinstance(right.model, PlanarContact)
    assert (left.model.mu, left.model.torsion_mu) == (0.4, 0.002)
    np.testing.assert_array_equal(left.model.stiffness_matrix, np.diag([1e4, 1e4, 2e4, 1.5]))
    np.testing.assert_array_equal(right.model.stiffness_matrix, 5e3 * np.eye(6))
    np.testing.assert_allclose(left.rotation[:, 0], [0, 0, 1], atol=1e-15)
    assert [f.tip for f in spec.grasp.hand.fingers] == ["left_tip", "right_tip"]
    np.testing.assert_array_equal(spec.grasp.object_origin, [0, 0.01, 0])
    np.testing.assert_array_equal(spec.forces, [0, 0, -2, 0, 0, 0, -2, 0, 0, 0])
    assert not spec.forces.flags.writeable


def test_a_stiffness_matrix_may_be_given_in_full(tmp_path):
    text = TWO_FILE.replace(
        'model = { type = "point", mu = 0.5 }',
        'model = { type = "point", mu = 0.5, stiffness = [[2e3, 1e2, 0], [1e2, 2e3, 0], '
        "[0, 0, 4e3]] }",
        1,
    )
    model = load_grasp_file(write(tmp_path, text)).grasp.contacts[0].model
    assert isinstance(model, PointContact)
    np.testing.assert_array_equal(
        model.stiffness_matrix, [[2e3, 1e2, 0], [1e2, 2e3, 0], [0, 0, 4e3]]
    )


def test_a_parsed_dict_is_accepted():
    data = tomllib.loads(TWO_FILE)
    spec = grasp_from_dict(data, source="mine")
    assert spec.path is None
    data["colour"] = "red"
    with pytest.raises(InvalidInputError, match=r"^mine: colour: unknown key; expected one of"):
        grasp_from_dict(data, source="mine")


def test_external_wrench_is_balanced_by_the_forces(tmp_path):
    # the world pushes the object with 1 N along -x: the left finger presses 1 N harder
    text = TWO_FILE + "\n[forces]\nvalues = [0, 0, -5, 0, 0, -4]\n"
    spec = load_grasp_file(write(tmp_path, text + "external_wrench = [-1, 0, 0, 0, 0, 0]\n"))
    np.testing.assert_array_equal(spec.external_wrench, [-1, 0, 0, 0, 0, 0])
    assert not spec.external_wrench.flags.writeable
    with pytest.raises(UnbalancedForcesError, match="do not balance"):
        load_grasp_file(write(tmp_path, text + "external_wrench = [1, 0, 0, 0, 0, 0]\n"))


# -- every mistake names the file and the key ---------------------------------------------------

CONTACT0 = 'link = "left_tip"'

BAD_FILES = [
    # (replace this, with that, expected error, message pattern after "FILE: ")
    ('hand = "cutkosky_two_finger"', "", InvalidInputError, r"hand: missing; expected"),
    (
        'hand = "cutkosky_two_finger"',
        'hand = "cutkosky_two_finger"\ncolour = 1',
        InvalidInputError,
        r"colour: unknown key; expected one of: hand, tips, q, joint_stiffness",
    ),
    (
        'hand = "cutkosky_two_finger"',
        "hand = 3",
        InvalidInputError,
        r"hand: expected .* \(a string\), got 3",
    ),
    (
        'hand = "cutkosky_two_finger"',
        'hand = "no_such_hand"',
        InvalidInputError,
        r"hand: expected a bundled example hand \(allegro_left, .*\) or the path of a URDF file",
    ),
    (  # the XML parser's own message, with line and column
        'hand = "cutkosky_two_finger"',
        'hand = "broken.urdf"',
        URDFError,
        r"hand: URDF .* does not parse: unclosed token: line 1, column 7",
    ),
    (
        'hand = "cutkosky_two_finger"',
        'hand = "cutkosky_two_finger"\ntips = ["nail"]',
        UnknownNameError,
        r"tips: unknown link 'nail'; expected one of: palm, ",
    ),
    (
        "left_b = 500.0",
        "left_b = -500.0",
        InvalidInputError,
        r"joint_stiffness: joint_stiffness must be positive definite",
    ),
    (
        "left_b = 500.0",
        "left_b = nan",
        InvalidInputError,
        r"joint_stiffness.left_b: expected a finite number .* got nan",
    ),
    (
        "left_b = 500.0",
        "left_b = 500.0, elbow = 3",
        InvalidInputError,
        r"joint_stiffness: unknown joint 'elbow'; expected one of: left_a, left_b",
    ),
    (
        "left_b = 500.0, ",
        "",
        InvalidInputError,
        r"joint_stiffness: expected a value for every joint, missing \['left_b'\]",
    ),
    (
        "left_b = 500.0",
        'left_b = "stiff"',
        InvalidInputError,
        r"joint_stiffness.left_b: expected a number, got 'stiff'",
    ),
    (
        "left_b = 500.0",
        "left_b = true",
        InvalidInputError,
        r"joint_stiffness.left_b: expected a number, got True",
    ),
    (
        'hand = "cutkosky_two_finger"',
        'hand = "cutkosky_two_finger"\nq = [0, 0]',
        InvalidInputError,
        r"q: expected a list of 6 numbers \(Pinocchio order\) or a table, got \[0, 0\]",
    ),
    (
        'hand = "cutkosky_two_finger"',
        'hand = "cutkosky_two_finger"\nq = {knee = 1}',
        InvalidInputError,
        r"q: unknown joint 'knee'",
    ),
    (
        'hand = "cutkosky_two_finger"',
        'hand = "cutkosky_two_finger"\nobject_origin = [0, inf, 0]',
        InvalidInputError,
        r"object_origin\[1\]: expected a finite number",
    ),
    (
        CONTACT0,
        'link = "thumb"',
        UnknownNameError,
        r"contacts\[0\].link: unknown link 'thumb'; expected one of: palm, left_base",
    ),
    (
        CONTACT0,
        CONTACT0 + "\nfriction = 1",
        InvalidInputError,
        r"contacts\[0\].friction: unknown key; expected one of: link, point, normal, tangent",
    ),
    (
        "point = [-0.025, 0.0, 0.0]",
        "point = [-0.025, 0.0]",
        InvalidInputError,
        r"contacts\[0\].point: expected a list of 3 numbers",
    ),
    (
        "point = [-0.025, 0.0, 0.0]",
        "point = [-0.025, nan, 0.0]",
        InvalidInputError,
        r"contacts\[0\].point\[1\]: expected a finite number \(no nan or inf\), got nan",
    ),
    ("point = [-0.025, 0.0, 0.0]", "", InvalidInputError, r"contacts\[0\].point: missing"),
    (
        "normal = [-1.0, 0.0, 0.0]",
        "normal = [0.0, 0.0, 0.0]",
        InvalidInputError,
        r"contacts\[0\]: contact normal on 'left_tip' must be a non-zero 3-vector",
    ),
    (
        '{ type = "point", mu = 0.5 }',
        '{ type = "pointy", mu = 0.5 }',
        InvalidInputError,
        r"contacts\[0\].model.type: expected one of 'point', 'soft_finger', 'planar', 'rolling', "
        r"'soft_curved', got 'pointy'",
    ),
    (
        '{ type = "point", mu = 0.5 }',
        '{ type = "point", mu = -0.5 }',
        InvalidInputError,
        r"contacts\[0\].model: PointContact mu must be >= 0, got -0.5",
    ),
    (
        '{ type = "point", mu = 0.5 }',
        '{ type = "point" }',
        InvalidInputError,
        r"contacts\[0\].model.mu: missing; expected the Coulomb friction coefficient",
    ),
    (
        '{ type = "point", mu = 0.5 }',
        '{ type = "point", mu = 0.5, torsion_mu = 0.1 }',
        InvalidInputError,
        r"contacts\[0\].model.torsion_mu: not a parameter of a 'point' contact",
    ),
    (
        '{ type = "point", mu = 0.5 }',
        '{ type = "point", mu = 0.5, colour = 1 }',
        InvalidInputError,
        r"contacts\[0\].model.colour: unknown key; expected one of: type, mu",
    ),
    (
        '{ type = "point", mu = 0.5 }',
        '{ type = "point", mu = 0.5, stiffness = [1, 2] }',
        InvalidInputError,
        r"contacts\[0\].model: PointContact stiffness must be a scalar, a vector of 3",
    ),
    (
        '{ type = "point", mu = 0.5 }',
        '{ type = "point", mu = 0.5, stiffness = -1.0 }',
        InvalidInputError,
        r"contacts\[0\].model: PointContact stiffness must be positive definite",
    ),
    (
        "model = {",
        "model = 3 #",
        InvalidInputError,
        r"contacts\[0\].model: expected a table with keys type, mu",
    ),
]


TWO_FILE_FORCES = TWO_FILE + "\n[forces]\nvalues = [0, 0, -5, 0, 0, -5]\n"


def bad_file(tmp_path, old, new):
    """The two-finger file with forces, ``old`` replaced by ``new`` (once), a broken URDF beside."""
    assert old in TWO_FILE_FORCES, old
    (tmp_path / "broken.urdf").write_text("<robot><link")
    text = TWO_FILE_FORCES.replace(old, new, 1)
    if new.startswith("forces = "):
        text = text.replace("[forces]\nvalues = [0, 0, -5, 0, 0, -5]\n", "")
    return write(tmp_path, text)


BAD_FORCES = [
    (
        "values = [0, 0, -5, 0, 0, -5]",
        "values = [0, 0, -5, 0, 0]",
        InvalidInputError,
        r"forces.values: expected a list of 6 numbers, one per column of grasp.G \(c0.f_l, ",
    ),
    (
        "values = [0, 0, -5, 0, 0, -5]",
        "values = [0, 0, -5, 0, 0, -4]",
        UnbalancedForcesError,
        r"forces: contact forces do not balance the object: net wrench",
    ),
    (
        "values = [0, 0, -5, 0, 0, -5]",
        "values = [0, 0, -5, 0, 0, -5]\nmethod = 1",
        InvalidInputError,
        r"forces.method: expected \"qp\": select the forces .* \(a string\), got 1",
    ),
    (
        "values = [0, 0, -5, 0, 0, -5]",
        "values = [0, 0, -5, 0, 0, -5]\nexternal_wrench = [1]",
        InvalidInputError,
        r"forces.external_wrench: expected a list of 6 numbers",
    ),
    ("[forces]\n", "[nothing]\n", InvalidInputError, r"nothing: unknown key"),
    (
        'hand = "cutkosky_two_finger"',
        'forces = 5\nhand = "cutkosky_two_finger"',
        InvalidInputError,
        r"forces: expected a table with keys values, method, min_normal, .*, got 5",
    ),
    ("[[contacts]]", "[[contact]]", InvalidInputError, r"contact: unknown key"),
    ("point = [0.025", "point = [0.025 0", InvalidInputError, r"not a valid TOML file"),
]


@pytest.mark.parametrize(("old", "new", "error", "pattern"), BAD_FILES + BAD_FORCES)
def test_every_mistake_names_the_file_and_the_key(tmp_path, old, new, error, pattern):
    path = bad_file(tmp_path, old, new)
    with pytest.raises(error, match="^" + re.escape(str(path)) + ": " + pattern):
        load_grasp_file(path)


BAD_FORCE_OPTIONS = [
    (
        "values = [0, 0, -5, 0, 0, -5]",
        "values = [0, 0, -5, 0, 0, -5]\nbalance_tol = nan",
        InvalidInputError,
        r"forces.balance_tol: expected a finite number",
    ),
    (
        "values = [0, 0, -5, 0, 0, -5]",
        "values = [0, 0, -5, 0, 0, -5]\nbalance_tol = 0",
        InvalidInputError,
        r"forces.balance_tol: expected the relative tolerance .* > 0",
    ),
    (
        "values = [0, 0, -5, 0, 0, -5]",
        'values = [0, 0, -5, 0, 0, -5]\nbalance_tol = "1e-3"',
        InvalidInputError,
        r"forces.balance_tol: expected .*, got '1e-3'",
    ),
    (
        "values = [0, 0, -5, 0, 0, -5]",
        "values = [0, 0, -5, 0, 0, -5]\nproject = 1",
        InvalidInputError,
        r"forces.project: expected .* \(true or false\), got 1",
    ),
    (
        "values = [0, 0, -5, 0, 0, -5]",
        'method = "qp"\nmin_normal = 1.0\nproject = true',
        InvalidInputError,
        r"forces.project: only read with values",
    ),
    (
        'model = { type = "point", mu = 0.5 }',
        'model = { type = "point", mu = "0.5" }',
        InvalidInputError,
        r"contacts\[0\].model.mu: expected .*, got '0.5'",
    ),
    (
        'model = { type = "point", mu = 0.5 }',
        'model = { type = "point", mu = true }',
        InvalidInputError,
        r"contacts\[0\].model.mu: expected .*, got True",
    ),
    (
        'model = { type = "point", mu = 0.5 }',
        'model = { type = "point", mu = 0.5, stiffness = [[1, 0, 0], [0, 1], [0, 0, 1]] }',
        InvalidInputError,
        r"contacts\[0\].model.stiffness\[1\]: expected a list of 3 numbers \(a row of a",
    ),
    (
        'model = { type = "point", mu = 0.5 }',
        'model = { type = "point", mu = 0.5, stiffness = 1e-310 }',
        InvalidInputError,
        r"contacts\[0\].model: PointContact stiffness must have eigenvalues >= 1e-150",
    ),
]


@pytest.mark.parametrize(("old", "new", "error", "pattern"), BAD_FORCE_OPTIONS)
def test_bad_balance_options_and_quoted_numbers_name_the_file_and_the_key(
    tmp_path, old, new, error, pattern
):
    path = bad_file(tmp_path, old, new)
    with pytest.raises(error, match="^" + re.escape(str(path)) + ": " + pattern):
        load_grasp_file(path)


ROUNDED_FORCES = TWO_FILE + "\n[forces]\nvalues = [0, 0, -5, 0, 0, -5.001]\n"


def test_a_balance_tol_key_accepts_hand_typed_forces(tmp_path):
    with pytest.raises(UnbalancedForcesError, match="raise balance_tol or project"):
        load_grasp_file(write(tmp_path, ROUNDED_FORCES))
    spec = load_grasp_file(write(tmp_path, ROUNDED_FORCES + "balance_tol = 1e-3\n"))
    assert spec.balance_tol == 1e-3 and spec.force_change is None
    np.testing.assert_array_equal(spec.forces, [0, 0, -5, 0, 0, -5.001])
    spec.stiffness()  # checked again with the file's tolerance


def test_project_replaces_hand_typed_forces_by_balanced_ones_and_reports_the_change(tmp_path):
    with pytest.warns(GraspinWarning, match="projected onto the balanced set: changed by 0.0007"):
        spec = load_grasp_file(write(tmp_path, ROUNDED_FORCES + "project = true\n"))
    np.testing.assert_allclose(spec.forces, [0, 0, -5.0005, 0, 0, -5.0005], atol=1e-12)
    np.testing.assert_allclose(spec.force_change, [0, 0, -0.0005, 0, 0, 0.0005], atol=1e-12)
    spec.stiffness()


def test_what_is_not_a_grasp_file_is_one_error_naming_it(tmp_path):
    cases = {
        "folder": (tmp_path, GraspFileError, "is a folder"),
        "binary": (tmp_path / "binary.toml", InvalidInputError, "not a grasp file: binary"),
        "latin-1": (tmp_path / "latin.toml", InvalidInputError, "not a UTF-8 text file: byte 11"),
        "huge": (tmp_path / "huge.toml", GraspFileError, "10000001 bytes, larger than a grasp"),
        "nested": (tmp_path / "nested.toml", InvalidInputError, "not a grasp file: its arrays"),
        "device": (Path("/dev/null"), GraspFileError, "not a regular file \\(a character device"),
    }
    (tmp_path / "binary.toml").write_bytes(bytes(range(256)) * 4)
    (tmp_path / "latin.toml").write_bytes('hand = "caf\xe9"\n'.encode("latin-1"))
    with open(tmp_path / "huge.toml", "wb") as stream:
        stream.truncate(10_000_001)  # sparse: no disk used
    (tmp_path / "nested.toml").write_text("a = " + "[" * 100_000 + "]" * 100_000)
    for path, error, pattern in cases.values():
        with pytest.raises(error, match="^" + re.escape(str(path)) + ": " + pattern):
            load_grasp_file(path)


def test_a_named_pipe_without_a_writer_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "grasp.toml"
    os.mkfifo(fifo)
    # in a child process, so that a regression blocks only it (killed by the timeout)
    code = (
        "import sys; from graspin.io.grasp_file import load_grasp_file\n"
        "try:\n    load_grasp_file(sys.argv[1])\nexcept OSError as e:\n    print(e)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code, str(fifo)], capture_output=True, text=True, timeout=60
    )
    assert result.stdout.startswith(f"{fifo}: not a regular file (a named pipe)"), result


def test_a_missing_file_is_one_clear_error_naming_it_and_still_an_os_error(tmp_path):
    path = tmp_path / "nothing.toml"
    with pytest.raises(GraspFileError, match="^" + re.escape(str(path)) + ": no such grasp file"):
        load_grasp_file(path)
    with pytest.raises(OSError, match="no such grasp file"):
        load_grasp_file(path)


def test_a_contact_far_from_its_link_warns(tmp_path):
    path = write(
        tmp_path, TWO_FILE.replace("point = [-0.025, 0.0, 0.0]", "point = [-0.025, 0.2, 0.0]")
    )
    with pytest.warns(GraspinWarning, match="from the geometry of link 'left_tip'"):
        load_grasp_file(path)


# -- the bundled default grasp ------------------------------------------------------------------


def _generator():
    spec = importlib.util.spec_from_file_location(
        "make_default_grasp", ROOT / "examples" / "make_default_grasp.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _numbers(data) -> list[float]:
    """Every number of a parsed TOML document, in document order (keys sorted within tables)."""
    if isinstance(data, dict):
        return [x for key in sorted(data) for x in _numbers(data[key])]
    if isinstance(data, list):
        return [x for item in data for x in _numbers(item)]
    if isinstance(data, (int, float)) and not isinstance(data, bool):
        return [float(data)]
    return []


def test_regenerating_the_default_grasp_reproduces_the_file():
    bundled = tomllib.loads(default_grasp_path().read_text())
    regenerated = tomllib.loads(_generator().default_grasp_toml())
    assert _strings(bundled) == _strings(regenerated)
    np.testing.assert_allclose(_numbers(regenerated), _numbers(bundled), rtol=1e-9, atol=1e-12)


def _strings(data):
    if isinstance(data, dict):
        return {key: _strings(value) for key, value in data.items()}
    if isinstance(data, list):
        return [_strings(item) for item in data]
    return data if isinstance(data, str) else type(data).__name__


@pytest.fixture(scope="module")
def default():
    return load_grasp_file(default_grasp_path())


def test_default_grasp_is_the_allegro_hand_with_four_fingertips(default):
    grasp = default.grasp
    assert grasp.hand.path == example_hand_path("allegro_right")
    tips = ["link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"]
    assert [c.link for c in grasp.contacts] == tips
    model = grasp.hand.model
    assert np.all(grasp.q >= model.lowerPositionLimit) and np.all(
        grasp.q <= model.upperPositionLimit
    )
    assert all(isinstance(c.model, PointContact) and c.model.mu == 0.5 for c in grasp.contacts)
    assert (
        1.0
        <= np.min(np.diag(grasp.joint_stiffness))
        <= np.max(np.diag(grasp.joint_stiffness))
        <= 10
    )


def test_default_contacts_lie_on_the_tip_spheres_and_on_one_ball(default):
    grasp = default.grasp
    hand = grasp.hand
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, grasp.q)
    centre = grasp.object_origin
    radii = []
    for c in grasp.contacts:
        (collision,) = hand.urdf.link_map[c.link].collisions
        tip_radius = collision.geometry.sphere.radius
        assert tip_radius == 0.012
        tip_centre = data.oMf[hand.link_frame_id(c.link)].translation
        assert abs(np.linalg.norm(c.point - tip_centre) - tip_radius) < 1e-3
        # the contact is where the ball and the tip sphere touch: the normal points out of the
        # ball, into the fingertip
        np.testing.assert_allclose(c.point + tip_radius * c.normal, tip_centre, atol=1e-3)
        radii.append(np.linalg.norm(c.point - centre))
        np.testing.assert_allclose(c.normal, (c.point - centre) / radii[-1], atol=1e-9)
    assert 0.03 <= min(radii) and max(radii) <= 0.05
    np.testing.assert_allclose(radii, radii[0], rtol=1e-9)
    # the thumb opposes the three fingers
    normals = np.array([c.normal for c in grasp.contacts])
    assert normals[3] @ normals[:3].mean(axis=0) < -0.5


def test_default_forces_hold_the_balls_weight_with_friction_in_reserve(default):
    grasp, f = default.grasp, default.forces
    weight = 0.05 * 9.81  # [N], the 50 g ball
    np.testing.assert_allclose(default.external_wrench, [0, 0, -weight, 0, 0, 0], rtol=1e-12)
    # the hand carries the weight: G f = -W_ext = [0, 0, +weight, 0, 0, 0]
    np.testing.assert_allclose(grasp.G @ f, [0, 0, weight, 0, 0, 0], atol=1e-9)
    for c, s in zip(grasp.contacts, grasp.slices, strict=True):
        world = c.rotation @ f[s]
        pressing = -world @ c.normal
        tangential = np.linalg.norm(world - (world @ c.normal) * c.normal)
        assert pressing >= 1.0 - 1e-9  # min_normal
        assert tangential <= 0.8 * c.model.mu * pressing * (1 + 1e-9)  # friction_scale 0.8
    tau = np.abs(grasp.joint_torques(f))
    assert np.all(tau <= grasp.hand.model.effortLimit * (1 + 1e-9))
    assert default.internal_forces.status == "solved"
    np.testing.assert_array_equal(default.internal_forces.forces, f)
    result = default.stiffness()
    # stable with a comfortable margin (the earlier explicit 5 N squeeze gave 1.35)
    assert result.is_stable and 3.0 < result.critical_load < math.inf


# -- contacts found on an [object] --------------------------------------------------------------

SMALL_TIP = 0.001  # [m], the two-finger hand's tip collision spheres


def two_object_file(model: str = 'model = { type = "point", mu = 0.5 }', extra: str = "") -> str:
    """The two-finger hand at q = 0 holding a box between its tips, contacts found from geometry.

    The box is w - 2·0.001 m wide, so each tip sphere (radius 0.001 m) touches a face at
    x = ∓(w/2 - 0.001); it is offset by 2 mm along y, which moves O but not the contacts.
    """
    return f"""hand = "cutkosky_two_finger"
{JOINT_STIFFNESS_TABLE}

[object]
shape = "box"
size = [{W - 2 * SMALL_TIP}, 0.03, 0.02]
position = [0.0, 0.002, 0.0]
{model}
{extra}
"""


def listed_file(model: str) -> str:
    """The contacts of :func:`two_object_file` written out by hand, O at the box's centre."""
    x = W / 2 - SMALL_TIP
    return f"""hand = "cutkosky_two_finger"
{JOINT_STIFFNESS_TABLE}
object_origin = [0.0, 0.002, 0.0]

[[contacts]]
link = "left_tip"
point = [{-x}, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]
{model}

[[contacts]]
link = "right_tip"
point = [{x}, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]
{model}
"""


SQUEEZE = "\n[forces]\nvalues = [0, 0, -5, 0, 0, -5]\n"


def test_an_object_gives_the_contacts_written_out_by_hand(tmp_path):
    found = load_grasp_file(write(tmp_path, two_object_file(), "found.toml"))
    listed = load_grasp_file(write(tmp_path, listed_file('model = { type = "point", mu = 0.5 }')))
    assert found.object is not None and list(found.object.size) == [
        W - 2 * SMALL_TIP,
        0.03,
        0.02,
    ]
    assert [f.link for f in found.found_contacts] == ["left_tip", "right_tip"]
    assert all(abs(f.gap) < 1e-12 for f in found.found_contacts)
    # the object's position is O, not the contacts' centroid (y = 0)
    np.testing.assert_array_equal(found.grasp.object_origin, [0.0, 0.002, 0.0])
    for a, b in zip(found.grasp.contacts, listed.grasp.contacts, strict=True):
        np.testing.assert_allclose(a.point, b.point, atol=1e-12)
        np.testing.assert_allclose(a.normal, b.normal, atol=1e-12)
    np.testing.assert_allclose(found.stiffness().K, listed.stiffness().K, rtol=1e-12, atol=1e-9)
    assert listed.object is None and listed.found_contacts is None


def test_object_origin_and_tips_and_tolerance_are_read(tmp_path):
    text = two_object_file(extra='tips = ["right_tip"]\ntolerance = 2e-3')
    text = text.replace("[object]", "object_origin = [0.0, 0.0, 0.01]\n\n[object]")
    spec = load_grasp_file(write(tmp_path, text))
    assert [c.link for c in spec.grasp.contacts] == ["right_tip"]
    np.testing.assert_array_equal(spec.grasp.object_origin, [0.0, 0.0, 0.01])


def test_rolling_contacts_on_an_object_take_the_curvatures_found(tmp_path):
    # tip spheres of radius 1 mm on the box's flat faces: finger radius 1 mm, object flat
    found = load_grasp_file(
        write(
            tmp_path, two_object_file('model = { type = "rolling", mu = 0.5 }') + SQUEEZE, "a.toml"
        )
    )
    listed = load_grasp_file(
        write(
            tmp_path,
            listed_file(
                f'model = {{ type = "rolling", mu = 0.5, finger_radius = {SMALL_TIP}, '
                "object_radius = inf }"
            )
            + SQUEEZE,
            "b.toml",
        )
    )
    for c in found.grasp.contacts:
        assert isinstance(c.model, RollingContact)
        np.testing.assert_allclose(c.model.finger_curvature, np.eye(2) / SMALL_TIP, rtol=1e-9)
        np.testing.assert_allclose(c.model.object_curvature, np.zeros((2, 2)), atol=1e-9)
    assert listed.grasp.contacts[0].model.object_radius == math.inf
    K_found, K_listed = found.stiffness().K, listed.stiffness().K
    np.testing.assert_allclose(K_found, K_listed, rtol=1e-9, atol=1e-9 * np.abs(K_listed).max())
    # rolling on 1 mm tips differs from pointed ones (the rolling terms enter K)
    pointed = load_grasp_file(
        write(tmp_path, listed_file('model = { type = "point", mu = 0.5 }') + SQUEEZE, "c.toml")
    )
    assert np.abs(pointed.stiffness().K - K_listed).max() > 1e-6 * np.abs(K_listed).max()


def test_soft_curved_parameters_are_read(tmp_path):
    model = (
        'model = { type = "soft_curved", mu = 0.4, finger_radius = 0.01, object_radius = 0.2, '
        "torsion_mu = 0.003, stiffness = [1e4, 1e4, 2e4, 1.0, 1.0, 0.5] }"
    )
    spec = load_grasp_file(write(tmp_path, listed_file(model)))
    m = spec.grasp.contacts[0].model
    assert isinstance(m, SoftCurvedContact)
    assert (m.mu, m.finger_radius, m.object_radius, m.torsion_mu) == (0.4, 0.01, 0.2, 0.003)
    np.testing.assert_array_equal(m.stiffness_matrix, np.diag([1e4, 1e4, 2e4, 1.0, 1.0, 0.5]))


def test_forces_by_qp_hold_the_load_as_gently_as_allowed(tmp_path):
    # a 1 N load along -y on the two-finger hand's two point contacts: each takes 0.5 N
    # tangentially, which needs f_n >= 0.5 / (mu cos(pi/8)) = 1.08 N < min_normal: both press
    # exactly 2 N
    text = TWO_FILE + (
        '\n[forces]\nmethod = "qp"\nmin_normal = 2.0\nfacets = 8\nfriction_scale = 1.0\n'
        'objective = "min_squeeze"\ntorque_limits = [100, 100, 10, 100, 100, 10]\n'
        "external_wrench = [0, -1, 0, 0, 0, 0]\n"
    )
    spec = load_grasp_file(write(tmp_path, text))
    np.testing.assert_allclose(spec.internal_forces.normal_forces, [2.0, 2.0], atol=1e-7)
    f = spec.forces.reshape(2, 3)
    np.testing.assert_allclose(spec.grasp.G @ spec.forces, [0, 1, 0, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(np.abs(f[:, :2]).sum(axis=1), [0.5, 0.5], atol=1e-7)
    assert spec.force_options == {
        "min_normal": 2.0,
        "facets": 8,
        "friction_scale": 1.0,
        "torque_limits": spec.force_options["torque_limits"],
        "objective": "min_squeeze",
    }
    np.testing.assert_array_equal(spec.force_options["torque_limits"], [100, 100, 10] * 2)
    # the defaults: facets 8, friction_scale 1, no torque limits, min_squeeze
    short = TWO_FILE + '\n[forces]\nmethod = "qp"\nmin_normal = 2.0\n'
    spec = load_grasp_file(write(tmp_path, short, "short.toml"))
    assert spec.force_options == {
        "min_normal": 2.0,
        "facets": 8,
        "friction_scale": 1.0,
        "torque_limits": None,
        "objective": "min_squeeze",
    }
    np.testing.assert_allclose(spec.forces, [0, 0, -2, 0, 0, -2], atol=1e-7)


QP = '[forces]\nmethod = "qp"\nmin_normal = 1.0\n'

BAD_OBJECT_FILES = [
    # (file text, expected error, message pattern after "FILE: ")
    (
        two_object_file()
        + "\n"
        + TWO_FILE.split("\n", 2)[2].split("[[contacts]]", 1)[0]
        + "[[contacts]]"
        + TWO_FILE.split("[[contacts]]", 1)[1],
        InvalidInputError,
        r"expected either \[\[contacts\]\] tables or an \[object\] table .*, got both",
    ),
    (
        'hand = "cutkosky_two_finger"\njoint_stiffness = 1.0\n',
        InvalidInputError,
        r"expected either \[\[contacts\]\] tables or an \[object\] table .*, got neither",
    ),
    (
        two_object_file(extra="colour = 1"),
        InvalidInputError,
        r"object.colour: unknown key; expected one of: shape, radius, size",
    ),
    (
        two_object_file().replace('shape = "box"', ""),
        InvalidInputError,
        r"object.shape: missing; expected \"sphere\", \"box\"",
    ),
    (
        two_object_file().replace('shape = "box"', 'shape = "cone"'),
        InvalidInputError,
        r"object: object shape must be one of \['box', 'capsule', 'cylinder', 'sphere'\]",
    ),
    (
        two_object_file(extra="radius = 0.01"),
        InvalidInputError,
        r"object: unknown keys \['radius'\] for a box object",
    ),
    (
        two_object_file().replace("size = [", "size = [-"),
        InvalidInputError,
        r"object: ",
    ),
    (
        two_object_file(model=""),
        InvalidInputError,
        r"object.model: missing; expected the contact model of every contact found",
    ),
    (  # a fingertip that misses: the box 1 cm narrower
        two_object_file(extra='tips = ["left_tip", "right_tip"]').replace(
            f"size = [{W - 2 * SMALL_TIP}", f"size = [{W - 2 * SMALL_TIP - 0.01}"
        ),
        ContactGapError,
        r"object: fingertips do not touch the object within 0.001 m: 'left_tip' misses it by "
        r"0.005 m, 'right_tip' misses it by 0.005 m",
    ),
    (
        two_object_file().replace(f"size = [{W - 2 * SMALL_TIP}", "size = [0.08"),
        ContactGapError,
        r"object: fingertips do not touch the object within 0.001 m: 'left_tip' penetrates",
    ),
    (
        two_object_file(extra='tips = ["nail"]'),
        UnknownNameError,
        r"object.tips\[0\]: unknown link 'nail'",
    ),
    (
        two_object_file(extra="tips = []"),
        InvalidInputError,
        r"object.tips: expected a non-empty list of link names",
    ),
    (
        two_object_file(extra="tolerance = -1e-3"),
        InvalidInputError,
        r"object: tolerance \[m\] must be",
    ),
    (
        two_object_file('model = { type = "rolling", mu = 0.5, object_radius = 0.1 }'),
        InvalidInputError,
        r"object.model.object_radius: give it with finger_radius, or neither",
    ),
    (
        two_object_file('model = { type = "soft_curved", mu = 0.5, stiffness = 1e3 }'),
        InvalidInputError,
        r"object.model.finger_radius: missing; expected the fingertip's radius of curvature",
    ),
    (
        listed_file('model = { type = "rolling", mu = 0.5 }'),
        InvalidInputError,
        r"contacts\[0\].model.finger_radius: missing; expected the fingertip's radius",
    ),
    (
        listed_file('model = { type = "rolling", mu = 0.5, finger_radius = -0.01 }'),
        InvalidInputError,
        r"contacts\[0\].model: RollingContact finger_radius must be > 0 \[m\], got -0.01",
    ),
    (
        listed_file(
            'model = { type = "rolling", mu = 0.5, finger_radius = 0.01, object_radius = 0 }'
        ),
        InvalidInputError,
        r"contacts\[0\].model: RollingContact object_radius must be non-zero",
    ),
    (
        listed_file('model = { type = "rolling", mu = 0.5, finger_radius = inf }'),
        InvalidInputError,
        r"contacts\[0\].model.finger_radius: expected a finite number",
    ),
    (
        listed_file('model = { type = "soft_curved", mu = 0.5, finger_radius = 0.01 }'),
        InvalidInputError,
        r"contacts\[0\].model.stiffness: missing; expected fingertip stiffness",
    ),
    (
        listed_file('model = { type = "rolling", mu = 0.5, finger_radius = 0.01, torsion_mu = 1 }'),
        InvalidInputError,
        r"contacts\[0\].model.torsion_mu: not a parameter of a 'rolling' contact; expected: "
        r"mu, finger_radius, object_radius, stiffness",
    ),
    # [forces] by QP
    (TWO_FILE + '[forces]\nmethod = "qp"\n', InvalidInputError, r"forces.min_normal: missing"),
    (
        TWO_FILE + '[forces]\nmethod = "lp"\nmin_normal = 1.0\n',
        InvalidInputError,
        r"forces.method: expected \"qp\" \(or no method and the forces' values\), got 'lp'",
    ),
    (
        TWO_FILE + QP + "values = [0, 0, -1, 0, 0, -1]\n",
        InvalidInputError,
        r'forces.values: give either values or method = "qp", not both',
    ),
    (
        TWO_FILE + "[forces]\nvalues = [0, 0, -1, 0, 0, -1]\nmin_normal = 1.0\n",
        InvalidInputError,
        r'forces.min_normal: only read with method = "qp"',
    ),
    (
        TWO_FILE + '[forces]\nmethod = "qp"\nmin_normal = -1.0\n',
        InvalidInputError,
        r"forces.min_normal: expected the smallest pressing normal force .*, got -1.0",
    ),
    (
        TWO_FILE + QP + "torque_limits = [1, 1, 1, 1, 1, -1]\n",
        InvalidInputError,
        r"forces.torque_limits: expected torque limits > 0",
    ),
    (TWO_FILE + QP + "facets = 2\n", InvalidInputError, r"forces.facets: expected .* got 2"),
    (TWO_FILE + QP + "facets = 8.0\n", InvalidInputError, r"forces.facets: expected .* 8.0"),
    (
        TWO_FILE + QP + "friction_scale = 1.5\n",
        InvalidInputError,
        r"forces.friction_scale: expected the fraction s of mu .* got 1.5",
    ),
    (
        TWO_FILE + QP + 'torque_limits = "max"\n',
        InvalidInputError,
        r"forces.torque_limits: expected joint torque limits: \"urdf\" or nv numbers",
    ),
    (
        TWO_FILE + QP + "torque_limits = [1, 2]\n",
        InvalidInputError,
        r"forces.torque_limits: expected a list of 6 numbers \(velocity order\)",
    ),
    (
        TWO_FILE + QP + 'objective = "max_grip"\n',
        InvalidInputError,
        r"forces.objective: expected the objective: 'min_squeeze' or 'sum_normal'",
    ),
    (  # the prismatic joints a cannot press 1 N with 0.001 N: no forces within the limits
        TWO_FILE + QP + "torque_limits = [0.001, 0.001, 0.001, 0.001, 0.001, 0.001]\n",
        InfeasibleError,
        r"forces: ",
    ),
]


@pytest.mark.parametrize(("text", "error", "pattern"), BAD_OBJECT_FILES)
def test_object_and_qp_mistakes_name_the_file_and_the_key(tmp_path, text, error, pattern):
    path = write(tmp_path, text)
    with pytest.raises(error, match="^" + re.escape(str(path)) + ": " + pattern):
        load_grasp_file(path)


def test_a_qp_infeasible_file_says_why(tmp_path):
    from graspin.forces.limits import ForceLimits
    from graspin.forces.selection import select_internal_forces

    text = TWO_FILE + QP + "torque_limits = [0.001, 0.001, 0.001, 0.001, 0.001, 0.001]\n"
    path = write(tmp_path, text)
    with pytest.raises(InfeasibleError) as caught:
        load_grasp_file(path)
    grasp = load_grasp_file(write(tmp_path, TWO_FILE, "plain.toml")).grasp
    with pytest.raises(InfeasibleError) as direct:
        select_internal_forces(
            grasp, None, limits=ForceLimits(min_normal=1.0, torque_limits=[0.001] * 6)
        )
    assert str(caught.value) == f"{path}: forces: {direct.value}"


def test_rolling_from_geometry_on_an_edge_is_an_error(tmp_path):
    # the box turned 45° about z, its vertical edges on the tips: no curvature there
    side = (W / 2 - SMALL_TIP) * math.sqrt(2)
    text = two_object_file('model = { type = "rolling", mu = 0.5 }').replace(
        f"size = [{W - 2 * SMALL_TIP}, 0.03, 0.02]\nposition = [0.0, 0.002, 0.0]",
        f"size = [{side}, {side}, 0.02]\nrpy = [0.0, 0.0, {math.pi / 4}]",
    )
    path = write(tmp_path, text)
    with (
        pytest.warns(GraspinWarning, match="touches an edge or corner"),
        pytest.raises(
            InvalidInputError,
            match="^" + re.escape(f"{path}: object.model: fingertip 'left_tip' touches an edge"),
        ),
    ):
        load_grasp_file(path)


@pytest.mark.parametrize(
    ("error", "reason"),
    [(OSError(27, "File too large"), "File too large"), (MemoryError(), "out of memory")],
)
def test_a_read_that_fails_names_the_file_and_the_reason(tmp_path, monkeypatch, error, reason):
    path = write(tmp_path, TWO_FILE)

    def failing_open(*args, **kwargs):
        raise error

    # os.open stands in for a file system that fails ([Errno 12], [Errno 27])
    monkeypatch.setattr("graspin.io.grasp_file.os.open", failing_open)
    with pytest.raises(GraspFileError, match=f"^{re.escape(str(path))}: cannot read .*: {reason}$"):
        load_grasp_file(path)
