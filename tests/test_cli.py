"""The ``graspin`` command: stiffness of the default grasp and of files, hands, errors."""

from __future__ import annotations

import contextlib
import io
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_grasp_file import ROOT, SEED_FILE, bad_file, seed_structural_K, write

from graspin.__main__ import default_grasp_path, main
from graspin.catalog import example_hands
from graspin.grasp_file import load_grasp_file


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
    result = spec.grasp.stiffness(spec.forces)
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
    path = write(tmp_path, SEED_FILE)
    status, out, err = run(capsys, "stiffness", str(path), "--json")
    assert status == 0 and err == ""
    report = json.loads(out)
    np.testing.assert_allclose(report["K"], seed_structural_K(), rtol=1e-9, atol=1e-9)
    rigid, free = np.array(report["rigid"]), np.array(report["free"])
    np.testing.assert_allclose(rigid.T @ rigid, np.diag([0, 0, 1, 0, 1, 0.0]), atol=1e-9)
    np.testing.assert_allclose(free.T @ free, np.diag([0, 0, 0, 1, 0, 0.0]), atol=1e-9)
    assert report["forces"] is None and report["critical_load"] is None
    status, out, _ = run(capsys, "stiffness", str(path))
    assert "rigid directions (2, blocked by rigid contacts)" in out
    assert "free directions (1, moving no contact" in out
    assert "contact forces: none" in out and "critical load" not in out


def test_infinite_critical_load_is_written_as_a_string(tmp_path, capsys):
    # squeezing the seed hand's point fingers: the text states whether it is finite
    path = write(tmp_path, SEED_FILE + "\n[forces]\nvalues = [0, 0, -5, 0, 0, -5]\n")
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
    ('hand = "seed_two_finger"', 'hand = "seed_two_finger"\ncolour = 1', "colour: unknown key"),
    ("left_b = 500.0", 'left_b = "stiff"', "joint_stiffness.left_b: expected a number"),
    ('link = "left_tip"', 'link = "thumb"', "contacts[0].link: unknown link 'thumb'"),
    ("point = [-0.025, 0.0, 0.0]", "point = [-0.025, nan, 0.0]", "point[1]: expected a finite"),
    ("values = [0, 0, -5, 0, 0, -5]", "values = [0, 0, -5]", "forces.values: expected a list"),
    ("values = [0, 0, -5, 0, 0, -5]", "values = [0, 0, -5, 0, 0, -4]", "do not balance"),
    ('hand = "seed_two_finger"', 'hand = "broken.urdf"', "does not parse"),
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
    path = write(tmp_path, SEED_FILE)
    status, out, err = run(capsys, "stiffness", str(path), "-v")
    assert status == 0 and "grasp stiffness K" in out
    assert f"graspin: INFO: graspin.cli: reading grasp file {path}" in err.splitlines()
    assert "DEBUG" not in err
    status, _, err = run(capsys, "-vv", "stiffness", str(path))
    assert status == 0 and "graspin: DEBUG: graspin.hand: loaded" in err
    status, _, err = run(capsys, "stiffness", str(path))
    assert status == 0 and err == ""  # logging is off again


def test_warnings_print_one_line_each(tmp_path, capsys):
    path = write(
        tmp_path, SEED_FILE.replace("point = [-0.025, 0.0, 0.0]", "point = [-0.025, 0.2, 0.0]")
    )
    status, out, err = run(capsys, "stiffness", str(path))
    assert status == 0 and "grasp stiffness K" in out
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("graspin: warning: contact 0 at")


def test_hand_lists_links_fingers_and_joints(capsys):
    status, out, err = run(capsys, "hand", "seed_two_finger")
    assert status == 0 and err == ""
    lines = out.splitlines()
    assert "  left_tip" in lines and "  right_c_link" in lines
    assert "  left_tip: tip left_tip, joints left_a, left_b, left_c" in lines
    # the seed finger's c joint is revolute about z, q index 2, limits of the URDF
    assert "  left_c           revolute   [0 0 1]  q[2]  [-1.57, 1.57]" in lines
    assert "  right_a          prismatic  [1 0 0]  q[3]  [-0.05, 0.05]" in lines


def test_hand_by_path_and_unknown_hand(tmp_path, capsys):
    from graspin.catalog import example_hand_path

    urdf = tmp_path / "two.urdf"
    shutil.copy(example_hand_path("seed_two_finger"), urdf)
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
    broken = bad_file(tmp_path, 'hand = "seed_two_finger"', 'hand = "broken.urdf"')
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
