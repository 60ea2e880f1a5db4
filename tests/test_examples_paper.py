"""The Section 5.1 example runs, and its side-by-side numbers are what it says they are."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import numpy as np
import pytest

EXAMPLE = Path(__file__).parents[1] / "examples" / "section5_pointed.py"


@pytest.fixture(scope="module")
def example():
    return runpy.run_path(str(EXAMPLE))  # not as __main__: the functions, nothing printed


def k1_by_hand(rf, kb, kc, f):
    """K_1 = k_b (k_c − f r_f)/(k_b r_f² + k_c − f r_f), tests/test_paper_section2.py."""
    return kb * (kc - f * rf) / (kb * rf**2 + kc - f * rf)


def test_the_example_prints_the_three_tables(capsys):
    runpy.run_path(str(EXAMPLE), run_name="__main__")
    out = capsys.readouterr().out
    for heading in ("Table 5-1", "Table 5-2", "Table 5-3", "Stability limits"):
        assert heading in out
    # zero preload: Cutkosky & Wright (C&W), graspin and finite differences print the same
    # 0.409836 N·m/rad
    assert re.search(r"K_θθ \[N·m/rad\]\s+0\.409836\s+0\.409836\s+0\.409836\s+1\.0000", out)
    assert re.search(r"K_yy \[N/m\]\s+459\.016\s+523\.364\s+523\.364", out)


def test_table_5_3_columns(example):
    for case in example["CASES"]:
        _, w, rf, ka, kb, kc, f = case
        rows = example["table_5_3_rows"](case)
        paper = np.array([r[1] for r in rows])
        ours = np.array([r[2] for r in rows])
        fd = np.array([r[3] for r in rows])
        assert np.abs(fd - ours).max() < 1e-6 * np.abs(ours).max()
        k1 = k1_by_hand(rf, kb, kc, f)
        np.testing.assert_allclose(ours, [2 * ka, 2 * k1, w**2 / 2 * k1 - w * f], rtol=1e-10)
        a, b = kb * rf / (kb * rf**2 + kc), kb * kc / (kb * rf**2 + kc)
        np.testing.assert_allclose(
            paper, [2 * ka, 2 * (b - a * f), w**2 / 2 * (b - a * f) - w * f], rtol=1e-12
        )
        if f == 0:
            np.testing.assert_allclose(paper, ours, rtol=1e-10)


def test_table_5_2_columns(example):
    for case in example["CASES"][1:3]:
        _, w, rf, ka, kb, kc, f = case
        rows = example["table_5_2_rows"](case)
        k1 = k1_by_hand(rf, kb, kc, f)
        # body axes: −∂g_y/∂θz = −(w/2) K_1 + f
        expected = [k1, -w / 2 * k1 + f, -w / 2 * k1, (w / 2) ** 2 * k1 - f * w / 2]
        ours = [r[2] for r in rows]
        fd = [r[3] for r in rows]
        np.testing.assert_allclose(ours, expected, rtol=1e-10)
        np.testing.assert_allclose(fd, ours, rtol=1e-6)


def test_stability_limits(example):
    limits = example["boundaries"](("", 0.05, 0.03, 1000.0, 800.0, 0.5, 0.0))
    lateral, paper_rotation, exact_rotation = limits.values()
    assert lateral == pytest.approx(0.5 / 0.03)
    r = 0.025
    assert r * k1_by_hand(0.03, 800.0, 0.5, exact_rotation) == pytest.approx(exact_rotation)
    assert paper_rotation < exact_rotation


def test_table_5_1(example):
    for name, paper, ours in example["table_5_1"]():
        assert ours == pytest.approx(paper, abs=1e-15), name
