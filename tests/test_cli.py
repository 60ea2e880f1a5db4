"""The ``graspin`` command: stiffness of the default grasp and of files, hands, errors."""

from __future__ import annotations

import contextlib
import io
import json
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from test_grasp_file import ROOT, TWO_FILE, bad_file, two_structural_K, write

from graspin.__main__ import default_grasp_path, main
from graspin.hands.catalog import example_hands
from graspin.io.grasp_file import load_grasp_file


def run(capsys, *argv):
    """``graspin argv...`` in-process: (status, stdout, stderr)."""
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


@pytest.fixture(scope="module")
def default_json():
    """The JSON report of the bundled default, computed once."""
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["stiffness", "--json"]) == 0
    return json.loads(buffer.getvalue())


def test_stiffness_of_the_default_prints_K_with_units(capsys):
    status, out, err = run(capsys, "stiffness")
    assert status == 0 and err == ""
    for text in ("N/m", "N/rad", "N·m/m", "N·m/rad", "θx", "θy", "θz", "fx", "mz"):
        assert text in out
    assert "principal stiffnesses" in out and "rigid directions: none" in out
    assert "stability: stable" in out and "critical load factor" in out
    # the printed K is the default grasp's K, row by row (5 significant digits)
    K = load_grasp_file(default_grasp_path()).stiffness().K
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.split()[:2] == ["x", "y"]) + 1
    printed = np.array([[float(x) for x in line.split()[1:]] for line in lines[start : start + 6]])
    np.testing.assert_allclose(printed, K, rtol=1e-4, atol=1e-4 * np.abs(K).max())


def test_json_of_the_default_equals_the_library(default_json):
    spec = load_grasp_file(default_grasp_path())
    # built again through the public API, not through the file's spec
    result = spec.grasp.stiffness(spec.forces, external_wrench=spec.external_wrench)
    np.testing.assert_allclose(default_json["K"], result.K, rtol=1e-12, atol=0)
    np.testing.assert_allclose(default_json["K_structural"], result.K_structural, rtol=1e-12)
    np.testing.assert_allclose(default_json["eigenvalues"], result.eigenvalues, rtol=1e-12)
    modes = np.array(default_json["modes"]).T
    # each direction is signed so that its largest component is positive
    signs = np.sign(np.sum(modes * result.modes, axis=0))
    np.testing.assert_allclose(modes, result.modes * signs, atol=1e-12)
    assert np.all(np.abs(modes).max(axis=0) == modes.max(axis=0))
    assert default_json["rigid"] == [] and default_json["free"] == []
    assert default_json["is_stable"] is True
    assert default_json["critical_load"] == pytest.approx(result.critical_load, rel=1e-12)
    assert default_json["rows"] == ["fx", "fy", "fz", "mx", "my", "mz"]
    assert default_json["units"]["moment/rotation"] == "N·m/rad"
    np.testing.assert_allclose(default_json["forces"], spec.forces, rtol=1e-15)


def test_principal_directions_diagonalise_K(default_json):
    K = np.array(default_json["K"])
    for value, mode in zip(default_json["eigenvalues"], default_json["modes"], strict=True):
        mode = np.array(mode)
        np.testing.assert_allclose(
            0.5 * (K + K.T) @ mode, value * mode, atol=1e-9 * np.abs(K).max()
        )


def test_stiffness_of_a_file_matches_the_closed_form(tmp_path, capsys):
    path = write(tmp_path, TWO_FILE)
    status, out, err = run(capsys, "stiffness", str(path), "--json")
    assert status == 0 and err == ""
    report = json.loads(out)
    np.testing.assert_allclose(report["K"], two_structural_K(), rtol=1e-9, atol=1e-9)
    rigid, free = np.array(report["rigid"]), np.array(report["free"])
    np.testing.assert_allclose(rigid.T @ rigid, np.diag([0, 0, 1, 0, 1, 0.0]), atol=1e-9)
    np.testing.assert_allclose(free.T @ free, np.diag([0, 0, 0, 1, 0, 0.0]), atol=1e-9)
    assert report["forces"] is None and report["critical_load"] is None
    status, out, _ = run(capsys, "stiffness", str(path))
    assert "rigid directions (2, blocked by rigid contacts)" in out
    assert "free directions (1, moving no contact" in out
    assert "contact forces: none" in out and "critical load" not in out


def test_infinite_critical_load_is_written_as_a_string(tmp_path, capsys):
    # squeezing the two-finger hand's point fingers: the text states whether it is finite
    path = write(tmp_path, TWO_FILE + "\n[forces]\nvalues = [0, 0, -5, 0, 0, -5]\n")
    status, out, _ = run(capsys, "stiffness", str(path), "--json")
    assert status == 0
    report = json.loads(out)
    expected = load_grasp_file(path).stiffness().critical_load
    if np.isinf(expected):
        assert report["critical_load"] == "inf"
    else:
        assert report["critical_load"] == pytest.approx(expected, rel=1e-12)
    json.dumps(report, allow_nan=False)  # strict JSON: no NaN or Infinity anywhere


BAD = [
    # (replace, with, text the one error line must hold)
    (
        'hand = "cutkosky_two_finger"',
        'hand = "cutkosky_two_finger"\ncolour = 1',
        "colour: unknown key",
    ),
    ("left_b = 500.0", 'left_b = "stiff"', "joint_stiffness.left_b: expected a number"),
    ('link = "left_tip"', 'link = "thumb"', "contacts[0].link: unknown link 'thumb'"),
    ("point = [-0.025, 0.0, 0.0]", "point = [-0.025, nan, 0.0]", "point[1]: expected a finite"),
    ("values = [0, 0, -5, 0, 0, -5]", "values = [0, 0, -5]", "forces.values: expected a list"),
    ("values = [0, 0, -5, 0, 0, -5]", "values = [0, 0, -5, 0, 0, -4]", "do not balance"),
    ('hand = "cutkosky_two_finger"', 'hand = "broken.urdf"', "does not parse"),
    ("point = [0.025", "point = [0.025 0", "not a valid TOML file"),
]


@pytest.mark.parametrize(("old", "new", "message"), BAD)
def test_a_bad_file_gives_one_line_and_status_2(tmp_path, capsys, old, new, message):
    path = bad_file(tmp_path, old, new)
    status, out, err = run(capsys, "stiffness", str(path))
    assert status == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"graspin: error: {path}: ") and message in lines[0]
    assert "Traceback" not in err


def test_a_missing_file_gives_one_line_and_status_2(tmp_path, capsys):
    status, out, err = run(capsys, "stiffness", str(tmp_path / "nothing.toml"))
    assert status == 2 and out == ""
    assert err.startswith("graspin: error: ") and "nothing.toml" in err
    assert len(err.splitlines()) == 1


def test_verbose_shows_the_traceback(tmp_path, capsys):
    path = bad_file(tmp_path, 'link = "left_tip"', 'link = "thumb"')
    status, _, err = run(capsys, "stiffness", str(path), "-v")
    assert status == 2
    assert "Traceback" in err and "UnknownNameError" in err
    assert err.splitlines()[-1].startswith("graspin: error: ")
    status, _, err = run(capsys, "-v", "stiffness", str(path))
    assert status == 2 and "Traceback" in err


def test_verbose_logs_to_stderr(tmp_path, capsys):
    path = write(tmp_path, TWO_FILE)
    status, out, err = run(capsys, "stiffness", str(path), "-v")
    assert status == 0 and "grasp stiffness K" in out
    assert f"graspin: INFO: graspin.cli: reading grasp file {path}" in err.splitlines()
    assert "DEBUG" not in err
    status, _, err = run(capsys, "-vv", "stiffness", str(path))
    assert status == 0 and "graspin: DEBUG: graspin.hands.hand: loaded" in err
    status, _, err = run(capsys, "stiffness", str(path))
    assert status == 0 and err == ""  # logging is off again


def test_warnings_print_one_line_each(tmp_path, capsys):
    path = write(
        tmp_path, TWO_FILE.replace("point = [-0.025, 0.0, 0.0]", "point = [-0.025, 0.2, 0.0]")
    )
    status, out, err = run(capsys, "stiffness", str(path))
    assert status == 0 and "grasp stiffness K" in out
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("graspin: warning: contact 0 at")


def test_hand_lists_links_fingers_and_joints(capsys):
    status, out, err = run(capsys, "hand", "cutkosky_two_finger")
    assert status == 0 and err == ""
    lines = out.splitlines()
    assert "  left_tip" in lines and "  right_c_link" in lines
    assert "  left_tip: tip left_tip, joints left_a, left_b, left_c" in lines
    # the two-finger hand's c joint is revolute about z, q index 2, limits of the URDF
    assert "  left_c           revolute   [0 0 1]  q[2]  [-1.57, 1.57]" in lines
    assert "  right_a          prismatic  [1 0 0]  q[3]  [-0.05, 0.05]" in lines


def test_hand_by_path_and_unknown_hand(tmp_path, capsys):
    from graspin.hands.catalog import example_hand_path

    urdf = tmp_path / "two.urdf"
    shutil.copy(example_hand_path("cutkosky_two_finger"), urdf)
    status, out, _ = run(capsys, "hand", str(urdf))
    assert status == 0 and "right_tip" in out
    status, out, err = run(capsys, "hand", "no_such_hand")
    assert status == 2 and out == "" and len(err.splitlines()) == 1
    assert err.startswith("graspin: error: ") and "no_such_hand" in err


def test_examples_lists_the_bundled_hands(capsys):
    for command in ("examples", "hands"):
        status, out, _ = run(capsys, command)
        assert status == 0
        assert out.split() == example_hands()
    assert "allegro_right" in example_hands()


def test_the_installed_console_script_runs(tmp_path):
    script = shutil.which("graspin", path=str(Path(sys.executable).parent))
    assert script is not None, "the graspin console script is not installed beside python"
    done = subprocess.run(
        [script, "stiffness", "--json"], capture_output=True, text=True, timeout=300, check=False
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    K = load_grasp_file(default_grasp_path()).stiffness().K
    np.testing.assert_allclose(report["K"], K, rtol=1e-12)
    # outside pytest nothing captures log records: a broken URDF must still give one line
    broken = bad_file(tmp_path, 'hand = "cutkosky_two_finger"', 'hand = "broken.urdf"')
    done = subprocess.run(
        [script, "stiffness", str(broken)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith(f"graspin: error: {broken}: hand: URDF ")
    assert len(done.stderr.splitlines()) == 1, done.stderr


def _readme_block(language: str, after: str) -> str:
    """The first ```language block of the README after the text ``after``."""
    text = (ROOT / "README.md").read_text()
    start = text.index(f"```{language}\n", text.index(after)) + len(language) + 4
    return text[start : text.index("```", start)]


def _numbers(text: str) -> np.ndarray:
    return np.array([float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", text)])


def test_readme_quick_start_output_is_the_current_output(capsys):
    status, out, _ = run(capsys, "stiffness")
    assert status == 0
    readme = _readme_block("text", "## Quick start")
    assert [line.split()[:1] for line in readme.splitlines()] == [
        line.split()[:1] for line in out.splitlines()
    ]
    # printed to 4 decimals or 5 significant digits
    np.testing.assert_allclose(_numbers(readme), _numbers(out), rtol=1e-4, atol=1e-4)


def test_readme_grasp_file_example_runs(tmp_path, capsys):
    path = write(tmp_path, _readme_block("toml", "## Grasp files"))
    status, out, err = run(capsys, "stiffness", str(path), "--json")
    assert status == 0 and err == ""
    assert json.loads(out)["is_stable"] is True


def test_readme_python_example_prints_what_it_says(capsys):
    code = _readme_block("python", "## Python API")
    exec(compile(code, "README.md", "exec"), {"__name__": "readme"})
    out = capsys.readouterr().out
    readme = _readme_block("text", "\nprints\n")
    printed, expected = _numbers(out), _numbers(readme)
    assert printed.shape == expected.shape
    # the last number is the finite-difference error of the quasi-static solver
    np.testing.assert_allclose(printed[:-1], expected[:-1], rtol=1e-4, atol=1e-4)
    assert printed[-1] < 1e-6


# -- forces by QP and slip margins --------------------------------------------------------------


def _generator():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "make_default_grasp", ROOT / "examples" / "make_default_grasp.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_default_json_equals_a_direct_api_computation(default_json):
    # the default grasp rebuilt from the generator's numbers through the public API, not the file
    import graspin

    gen = _generator()
    hand = graspin.Hand.from_example("allegro_right")
    q = hand.configuration(gen.JOINTS)
    centre, radius = gen.ball()
    found = graspin.find_contacts(
        hand, q, graspin.Sphere(radius, pose=centre), model=graspin.PointContact(0.5),
        tips=list(gen.TIPS),
    )  # fmt: skip
    grasp = graspin.Grasp(
        hand, q, [f.contact for f in found], joint_stiffness=3.0, object_origin=centre
    )
    weight = np.array([0, 0, -0.05 * 9.81, 0, 0, 0])
    limits = graspin.ForceLimits(min_normal=1.0, friction_scale=0.8, torque_limits="urdf")
    selected = graspin.select_internal_forces(grasp, weight, limits=limits)
    result = grasp.stiffness(selected.forces, external_wrench=weight)
    close = dict(rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(default_json["K"], result.K, rtol=1e-9, atol=1e-9 * 2e4)
    np.testing.assert_allclose(default_json["forces"], selected.forces, **close)
    np.testing.assert_allclose(default_json["external_wrench"], weight, **close)
    np.testing.assert_allclose(default_json["object_origin"], centre, **close)
    assert default_json["critical_load"] == pytest.approx(result.critical_load, rel=1e-9)
    origin = default_json["force_origin"]
    assert origin["method"] == "qp" and origin["status"] == "solved"
    assert origin["objective"] == "min_squeeze" and origin["torque_limits"] == "urdf"
    assert (origin["min_normal"], origin["friction_scale"], origin["facets"]) == (1.0, 0.8, 8)
    loads = default_json["contact_loads"]
    assert [c["link"] for c in loads] == list(gen.TIPS)
    np.testing.assert_allclose([c["normal_force"] for c in loads], selected.normal_forces, **close)
    np.testing.assert_allclose([c["alpha"] for c in loads], selected.alpha, **close)
    margins = default_json["slip_margins"]
    assert [m["direction"] for m in margins] == [
        "force +x", "force -x", "force +y", "force -y", "force +z", "force -z",
        "moment x", "moment y", "moment z",
    ]  # fmt: skip
    for m in margins:
        d = np.array(m["wrench"])
        passive = graspin.passive_slip(grasp, selected.forces, d, external_wrench=weight)
        assert m["passive"]["load"] == pytest.approx(passive.load, rel=1e-9)
        assert m["passive"]["contact"] == passive.contact
        assert m["passive"]["link"] == gen.TIPS[passive.contact]
        assert m["passive"]["event"] == passive.event == "slip"
        active = graspin.active_slip(grasp, d, external_wrench=weight, limits=limits)
        assert m["active"]["load"] == pytest.approx(active.load, rel=1e-6)  # LP tolerance
        # re-optimising holds far more than the passive hand
        assert active.load > 10 * passive.load
    json.dumps(default_json, allow_nan=False)


def test_default_text_prints_the_forces_origin_and_the_slip_margins(capsys, default_json):
    status, out, err = run(capsys, "stiffness")
    assert status == 0 and err == ""
    assert "contact forces: QP min_squeeze (solved, " in out
    assert "min f_n 1 N, 0.8·mu, torque limits URDF" in out
    lines = out.splitlines()
    for i, load in enumerate(default_json["contact_loads"]):
        line = next(x for x in lines if x.startswith(f"  contact {i} {load['link']} "))
        assert f"f_n {load['normal_force']:7.3f} N" in line
        assert f"used friction α {load['alpha']:.3f}" in line
    start = lines.index("slip margins: extra load at O before the first contact slips [N, N·m]")
    rows = lines[start + 2 : start + 11]
    for row, m in zip(rows, default_json["slip_margins"], strict=True):
        assert row.startswith(f"  {m['direction']} ")
        words = row[len(m["direction"]) + 2 :].split()
        assert float(words[0]) == pytest.approx(m["passive"]["load"], rel=5e-4)
        assert words[1:3] == [f"({m['passive']['contact']},", f"{m['passive']['event']})"]
        assert float(words[3]) == pytest.approx(m["active"]["load"], rel=5e-4)


QUICK = """
import contextlib, io, json, sys
import graspin.forces.selection, graspin.forces.lp, graspin.forces.qp, graspin.forces.active_set
calls = {"daqp_qp": 0, "daqp_lp": 0, "proxsuite": 0, "lp": 0, "kept_lp": 0}
def counted(kind, solve):
    def wrapper(*args, **kwargs):
        calls[kind(kwargs) if callable(kind) else kind] += 1
        return solve(*args, **kwargs)
    return wrapper
qp, lp, selection = graspin.forces.qp, graspin.forces.lp, graspin.forces.selection
daqp = graspin.forces.active_set
daqp.solve_stacked = selection.solve_stacked = counted(
    lambda kw: "daqp_lp" if kw.get("lp") else "daqp_qp", daqp.solve_stacked)
daqp.ActiveSetModel.solve = counted("daqp_qp", daqp.ActiveSetModel.solve)
qp.solve_qp = selection.solve_qp = counted("proxsuite", qp.solve_qp)
lp.solve_lp = selection.solve_lp = counted("lp", lp.solve_lp)
lp.ColumnLP.solve = counted("kept_lp", lp.ColumnLP.solve)
from graspin.__main__ import main
with contextlib.redirect_stdout(io.StringIO()):
    status = main(["stiffness"])
numba_loaded = "numba" in sys.modules
compiled = []
if numba_loaded:
    from numba.core.registry import CPUDispatcher
    compiled = sorted(
        f"{name}.{key}" for name, module in list(sys.modules.items())
        if name.startswith("graspin")
        for key, f in vars(module).items() if isinstance(f, CPUDispatcher) and f.signatures
    )
print(json.dumps({"status": status, "numba_loaded": numba_loaded, "compiled": compiled, **calls}))
"""


def test_the_default_command_is_quick():
    # What makes it quick, counted rather than timed (a wall-clock bound fails on a loaded
    # machine): numba is not even loaded (the one-off K takes the reference until a few
    # evaluations ask for the kernels), no numba kernel is compiled, and
    # the solves are one force-selection QP, one more for the re-optimising hand's forces at
    # the load W₀ (shared by the nine slip directions), and the nine slip LPs, all by DAQP:
    # none by proxsuite or HiGHS (their fallbacks).
    done = subprocess.run(
        [sys.executable, "-c", QUICK], capture_output=True, text=True, check=False, timeout=300
    )
    assert done.returncode == 0, done.stderr
    counts = json.loads(done.stdout)
    assert counts == {"status": 0, "numba_loaded": False, "compiled": [], "daqp_qp": 2,
                      "daqp_lp": 9, "proxsuite": 0, "lp": 0, "kept_lp": 0}  # fmt: skip


def test_a_direction_the_grasp_does_not_resist_is_named(tmp_path, capsys):
    # the two-finger hand's two point contacts do not resist a moment about their line (x); forces
    # given, so there is no re-optimising column
    path = write(tmp_path, TWO_FILE + "\n[forces]\nvalues = [0, 0, -5, 0, 0, -5]\n")
    status, out, _ = run(capsys, "stiffness", str(path))
    assert status == 0
    assert "contact forces: given, |f| = 7.071 N" in out
    assert "\n  moment x    not resisted\n" in out
    assert "re-optimising" not in out
    status, out, _ = run(capsys, "stiffness", str(path), "--json")
    report = json.loads(out)
    assert report["force_origin"] == {"method": "given"}
    by_direction = {m["direction"]: m for m in report["slip_margins"]}
    assert by_direction["moment x"]["passive"] == "not resisted"
    assert all(m["active"] is None for m in report["slip_margins"])
    # a force along x: the fingers' equal springs k_a share it, so the left finger unloads by
    # half the load and separates at 2·5 N
    assert by_direction["force +x"]["passive"]["event"] == "separation"
    assert by_direction["force +x"]["passive"]["contact"] == 0
    assert by_direction["force +x"]["passive"]["load"] == pytest.approx(10.0, rel=1e-9)
    assert [c["normal_force"] for c in report["contact_loads"]] == [5.0, 5.0]


def test_an_object_file_and_its_errors_on_the_command_line(tmp_path, capsys):
    from test_grasp_file import two_object_file

    path = write(tmp_path, two_object_file())
    status, out, _ = run(capsys, "stiffness", str(path))
    assert status == 0 and "2 contacts found on a box (PointContact)" in out
    missing = write(
        tmp_path,
        two_object_file(extra='tips = ["left_tip", "right_tip"]').replace(
            "size = [0.048", "size = [0.038"
        ),
        "miss.toml",
    )
    status, out, err = run(capsys, "stiffness", str(missing))
    assert status == 2 and out == "" and len(err.splitlines()) == 1
    assert err.startswith(f"graspin: error: {missing}: object: fingertips do not touch")


def test_readme_object_and_qp_blocks_use_the_files_keys(tmp_path, capsys):
    from graspin.io.grasp_file import DESIGN_KEYS, FORCES_KEYS, OBJECT_KEYS

    text = (ROOT / "README.md").read_text()
    start = text.index("## Grasp files")
    blocks = text[start : text.index("## The `graspin` command")].split("```toml\n")[2:]
    obj, forces, design = (tomllib.loads(block[: block.index("```")]) for block in blocks)
    assert set(obj["object"]) <= set(OBJECT_KEYS) and obj["object"]["shape"] == "sphere"
    assert set(forces["forces"]) <= set(FORCES_KEYS) and forces["forces"]["method"] == "qp"
    # the [forces] block on the default's ball and joints runs
    default = tomllib.loads(default_grasp_path().read_text())
    default["forces"] = forces["forces"]
    from graspin.io.grasp_file import grasp_from_dict

    assert grasp_from_dict(default).stiffness().is_stable
    # the [design] block too: its target is the peg example's, reached within its bounds
    assert set(design["design"]) <= set(DESIGN_KEYS)
    default["design"] = design["design"]
    spec = grasp_from_dict(default)
    result = spec.design.run(spec.grasp, spec.forces, spec.external_wrench)
    assert result.reached, result.summary()


# -- a hand nobody picked, and analyses that fail -----------------------------------------------


def gripper_file(tmp_path) -> Path:
    """A grasp file of the three-finger gripper (3 revolute joints a finger, sphere tips).

    Contacts listed, forces by QP within the URDF's effort limits (2 N·m): proxsuite called 3
    of its 9 slip LPs infeasible, so ``graspin stiffness`` exited 2 and printed no K.
    """
    from test_slip import GRIPPER_Q, three_finger_contacts, three_finger_gripper_urdf

    from graspin.hands.hand import Hand

    urdf = three_finger_gripper_urdf()
    (tmp_path / "gripper.urdf").write_text(urdf)
    found, ball = three_finger_contacts(Hand.from_xml(urdf), GRIPPER_Q)
    lines = [
        'hand = "gripper.urdf"',
        "joint_stiffness = 5.0",
        f"q = {GRIPPER_Q.tolist()}",
        f"object_origin = {ball.tolist()}",
    ]
    for link, point, normal in found:
        lines += [
            "[[contacts]]",
            f'link = "{link}"',
            f"point = {point.tolist()}",
            f"normal = {normal.tolist()}",
            'model = { type = "point", mu = 0.5 }',
        ]
    lines += [
        "[forces]",
        'method = "qp"',
        "min_normal = 1.0",
        'torque_limits = "urdf"',
        "external_wrench = [0, 0, -0.5, 0, 0, 0]",
    ]
    return write(tmp_path, "\n".join(lines) + "\n")


def test_the_three_finger_grippers_nine_slip_lps_solve(tmp_path, capsys):
    import graspin

    path = gripper_file(tmp_path)
    status, out, err = run(capsys, "stiffness", str(path))
    assert status == 0 and err == "", err
    assert "grasp stiffness K" in out and "failed" not in out
    status, out, err = run(capsys, "stiffness", str(path), "--json")
    assert status == 0 and err == ""
    report = json.loads(out)
    assert report["errors"] == []
    spec = load_grasp_file(path)
    limits = graspin.ForceLimits(
        **{k: v for k, v in spec.force_options.items() if k != "objective"}
    )
    for m in report["slip_margins"]:
        active = graspin.active_slip(
            spec.grasp, np.array(m["wrench"]), external_wrench=spec.external_wrench, limits=limits
        )
        assert isinstance(m["active"]["load"], float) and m["active"]["load"] > 0
        assert m["active"]["load"] == pytest.approx(active.load, rel=1e-9)
        assert m["active"]["tied_contacts"] == list(active.tied_contacts)
    # proxsuite called these three infeasible; HiGHS holds about 48 N, 24 N and 0.68 N·m
    loads = {m["direction"]: m["active"]["load"] for m in report["slip_margins"]}
    assert 40 < loads["force +z"] < 60 and 20 < loads["force -z"] < 30
    assert 0.5 < loads["moment z"] < 1.0


def _failing(real, bad_direction, exc):
    """``real`` (a SlipAnalysis method), raising ``exc`` for ``bad_direction`` only."""

    def analysis(self, direction):
        if np.array_equal(direction, bad_direction):
            raise exc
        return real(self, direction)

    return analysis


def test_a_failing_analysis_is_marked_and_the_rest_of_the_report_stands(
    tmp_path, capsys, monkeypatch
):
    from graspin import SlipAnalysis
    from graspin.exceptions import ConvergenceError, InfeasibleError

    path = gripper_file(tmp_path)
    _, reference, _ = run(capsys, "stiffness", str(path), "--json")
    reference = json.loads(reference)
    moment_y, force_z = np.eye(6)[4], np.eye(6)[2]
    monkeypatch.setattr(
        SlipAnalysis,
        "active",
        _failing(SlipAnalysis.active, moment_y, InfeasibleError("the LP gave up")),
    )
    monkeypatch.setattr(
        SlipAnalysis,
        "passive",
        _failing(SlipAnalysis.passive, force_z, ConvergenceError("no\nway")),
    )
    status, out, err = run(capsys, "stiffness", str(path))
    assert status == 0
    assert err.splitlines() == [
        "graspin: warning: slip margin force +z (passive hand) failed: no way",
        "graspin: warning: slip margin moment y (re-optimising hand) failed: the LP gave up",
    ]
    assert "grasp stiffness K" in out and "critical load factor" in out
    lines = out.splitlines()
    row = next(x for x in lines if x.startswith("  moment y "))
    assert row.endswith("  failed (below)") and "(1, slip)" in row  # the passive half stands
    assert next(x for x in lines if x.startswith("  force +z ")).split()[2:4] == [
        "failed",
        "(below)",
    ]
    assert lines[-3:] == [
        "slip margins that failed (the others above are unaffected):",
        "  force +z, passive hand: no way",
        "  moment y, re-optimising hand: the LP gave up",
    ]
    status, out, err = run(capsys, "stiffness", str(path), "--json")
    assert status == 0 and len(err.splitlines()) == 2
    report = json.loads(out)
    assert report["K"] == reference["K"]
    assert report["errors"] == [
        {"analysis": "slip margin force +z (passive hand)", "error": "no way"},
        {"analysis": "slip margin moment y (re-optimising hand)", "error": "the LP gave up"},
    ]
    for m, ref in zip(report["slip_margins"], reference["slip_margins"], strict=True):
        expected = dict(ref)
        if m["direction"] == "force +z":
            expected["passive"] = {"error": "no way"}
        if m["direction"] == "moment y":
            expected["active"] = {"error": "the LP gave up"}
        assert m == expected


def test_an_error_that_is_no_graspin_error_is_marked_with_its_type(tmp_path, capsys, monkeypatch):
    from graspin import SlipAnalysis

    path = gripper_file(tmp_path)
    monkeypatch.setattr(
        SlipAnalysis,
        "active",
        _failing(SlipAnalysis.active, np.eye(6)[0], np.linalg.LinAlgError("Singular matrix")),
    )
    status, out, err = run(capsys, "stiffness", str(path), "--json")
    assert status == 0 and "Traceback" not in err
    assert json.loads(out)["slip_margins"][0]["active"] == {"error": "LinAlgError: Singular matrix"}


def test_k_failing_is_still_an_error_with_status_2(tmp_path, capsys, monkeypatch):
    from graspin.exceptions import SingularGraspError
    from graspin.io.grasp_file import GraspSpec

    def fails(self):
        raise SingularGraspError("the KKT matrix is singular")

    monkeypatch.setattr(GraspSpec, "stiffness", fails)
    status, out, err = run(capsys, "stiffness", str(gripper_file(tmp_path)))
    assert status == 2 and out == ""
    assert err == "graspin: error: the KKT matrix is singular\n"


def test_a_failing_critical_load_is_marked_and_k_still_printed(tmp_path, capsys, monkeypatch):
    from graspin.exceptions import ConvergenceError
    from graspin.mechanics.stiffness import GraspStiffness

    def fails(self):
        raise ConvergenceError("the pencil did not converge")

    monkeypatch.setattr(GraspStiffness, "critical_load", property(fails))
    path = gripper_file(tmp_path)
    status, out, err = run(capsys, "stiffness", str(path))
    assert status == 0 and "grasp stiffness K" in out and "slip margins" in out
    assert "critical load factor: failed: the pencil did not converge" in out.splitlines()
    assert err == "graspin: warning: critical load factor failed: the pencil did not converge\n"
    status, out, _ = run(capsys, "stiffness", str(path), "--json")
    report = json.loads(out)
    assert status == 0 and report["critical_load"] == {"error": "the pencil did not converge"}
    assert report["errors"] == [
        {"analysis": "critical load factor", "error": "the pencil did not converge"}
    ]


def test_slip_margins_use_the_files_balance_tolerance(tmp_path, capsys):
    # hand-typed forces 1e-5 (relative) out of balance, accepted by the file's balance_tol: the
    # passive slip margins check the balance with the same tolerance as K, and do not fail
    forces = "\n[forces]\nvalues = [0, 0, -5, 0, 0, -5.0001]\nbalance_tol = 1e-3\n"
    path = write(tmp_path, TWO_FILE + forces)
    status, out, err = run(capsys, "stiffness", str(path), "--json")
    assert status == 0 and err == "", err
    report = json.loads(out)
    assert report["errors"] == []
    by_direction = {m["direction"]: m for m in report["slip_margins"]}
    assert by_direction["force +x"]["passive"]["event"] == "separation"
    assert by_direction["force +x"]["passive"]["load"] == pytest.approx(10.0, rel=1e-4)


def test_the_reports_slip_margins_are_callable_from_python(tmp_path, capsys):
    from graspin.forces.margins import SLIP_DIRECTIONS, contact_loads, slip_margins

    path = gripper_file(tmp_path)
    _, out, _ = run(capsys, "stiffness", str(path), "--json")
    report = json.loads(out)
    spec = load_grasp_file(path)
    margins = spec.slip_margins()
    assert [m.label for m in margins] == [label for label, _ in SLIP_DIRECTIONS]
    # the QP of each reading may differ in its last bits: compare to rounding
    for m, entry in zip(margins, report["slip_margins"], strict=True):
        assert m.passive_error is None and m.active_error is None
        assert m.passive.load == pytest.approx(entry["passive"]["load"], rel=1e-9)
        assert m.active.load == pytest.approx(entry["active"]["load"], rel=1e-9)
    # the same analysis from its arguments; forces given by value: no re-optimising hand
    again = slip_margins(
        spec.grasp,
        spec.forces,
        external_wrench=spec.external_wrench,
        directions=SLIP_DIRECTIONS[:2],
    )
    assert [m.passive.load for m in again] == [m.passive.load for m in margins[:2]]
    assert all(m.active is None and m.active_resisted for m in again)
    loads = contact_loads(spec.grasp, spec.forces)
    assert [f_n for f_n, _ in loads] == pytest.approx(
        [c["normal_force"] for c in report["contact_loads"]]
    )


def test_slip_margins_of_a_file_without_forces_are_an_error(tmp_path):
    from graspin.exceptions import InvalidInputError

    spec = load_grasp_file(write(tmp_path, TWO_FILE))
    with pytest.raises(InvalidInputError, match=r"grasp\.toml: slip margins need contact forces"):
        spec.slip_margins()


def test_bases_of_several_directions_are_canonical_whatever_basis_lapack_returns():
    from scipy.stats import special_ortho_group

    from graspin.report import canonical_basis

    axes = np.eye(6)[:, [2, 4]]  # the two-finger grip's rigid z and θy
    rng = np.random.default_rng(5)
    for _ in range(5):
        turned = axes @ special_ortho_group.rvs(2, random_state=rng)
        np.testing.assert_allclose(canonical_basis(turned), axes, atol=1e-12)
    # a plane that is not axis-aligned: the same basis from any basis of it
    plane = np.linalg.qr(rng.normal(size=(6, 2)))[0]
    reference = canonical_basis(plane)
    np.testing.assert_allclose(reference.T @ reference, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(reference @ reference.T, plane @ plane.T, atol=1e-12)
    for _ in range(5):
        turned = plane @ special_ortho_group.rvs(2, random_state=rng)
        np.testing.assert_allclose(canonical_basis(turned), reference, atol=1e-9)


def test_a_repeated_principal_stiffness_prints_canonical_directions(tmp_path, capsys):
    from graspin.hands.synthetic import cartesian_fingers_urdf

    # the square held at its face centres by fingers of equal joint stiffness k in every axis:
    # translations are isotropic (4 k) and θx, θy alike (2 k r²), so any basis of each
    # eigenspace would be an answer
    points = np.array([[0.05, 0, 0], [0, 0.05, 0], [-0.05, 0, 0], [0, -0.05, 0]])
    (tmp_path / "square.urdf").write_text(cartesian_fingers_urdf(points, points / 0.05))
    lines = ['hand = "square.urdf"', "joint_stiffness = [" + ", ".join(["2000.0"] * 12) + "]"]
    lines.append("object_origin = [0.0, 0.0, 0.0]")
    for i, p in enumerate(points):
        lines += ["[[contacts]]", f'link = "finger{i}_tip"', f"point = {p.tolist()}"]
        lines += [f"normal = {(p / 0.05).tolist()}", 'model = { type = "point", mu = 0.5 }']
    path = write(tmp_path, "\n".join(lines) + "\n")
    status, out, _ = run(capsys, "stiffness", str(path), "--json")
    assert status == 0
    report = json.loads(out)
    values, modes = np.array(report["eigenvalues"]), np.array(report["modes"])
    np.testing.assert_allclose(values, [10, 10, 20, 8000, 8000, 8000], rtol=1e-9)
    np.testing.assert_allclose(modes, np.eye(6)[[3, 4, 5, 0, 1, 2]], atol=1e-12)
    assert "-0.0" not in out  # zeros are not signed
