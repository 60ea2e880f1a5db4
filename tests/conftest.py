"""Shared fixtures: the example hands and the default grasp, loaded once per test session.

Loading a hand parses its URDF or MJCF and builds its Pinocchio model (about 30 ms for the
Allegro hand, on a busy two-core machine); test files used to do it at import, once per file.
A :class:`graspin.Hand` is read-only once built (a :class:`graspin.Grasp` adds its contact
frames to its own copy of the model), so one instance serves every test of a session. A test
that changes a model in place must load its own with ``Hand.from_example`` instead of taking
one of these. A test file that needs a hand at collection (in a parametrisation) calls
:func:`example_hand`, the cache behind the fixtures (``from conftest import example_hand``).

Pinocchio models are not shared across processes: each pytest process (and each worker of a
parallel run) loads its own.
"""

from __future__ import annotations

import functools

import pytest

from graspin.fast import compiled, one_off
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.io.grasp_file import default_grasp_path, load_grasp_file

# A single StiffnessEvaluator.stiffness waits for the compiled kernels instead of taking the
# exact path while they compile (graspin.fast.compiled): every test sees the path it means to
# test, whatever the speed of the machine or the state of numba's cache (tests/test_compiled.py
# tests the path taken before they are ready).
compiled.background = False
# Grasp.stiffness takes the reference code, never the compiled one-off path
# (graspin.fast.one_off): the tests that compare the fast paths with Grasp.stiffness compare
# them with the reference; tests/test_one_off_fast_path.py turns it on.
one_off.enabled = False


@functools.cache
def example_hand(name: str) -> Hand:
    """The example hand ``name`` (see ``graspin examples``), loaded once per process."""
    return Hand.from_example(name)


@pytest.fixture(scope="session")
def allegro() -> Hand:
    """The Allegro right hand of example-robot-data: 4 fingers, 16 revolute joints."""
    return example_hand("allegro_right")


@pytest.fixture(scope="session")
def two_finger() -> Hand:
    """Cutkosky & Wright's planar two-finger hand (Section 5): joints a, b, c per finger."""
    return example_hand("cutkosky_two_finger")


@pytest.fixture(scope="session")
def trifinger() -> Hand:
    """Three copies of finger_edu, 120° apart (urdf/trifinger_edu.urdf)."""
    return example_hand("trifinger_edu")


@pytest.fixture(scope="session")
def finger_edu() -> Hand:
    """example-robot-data's single TriFinger-style finger: 3 revolute joints."""
    return example_hand("finger_edu")


@pytest.fixture(scope="session")
def default_grasp() -> Grasp:
    """The bundled default grasp (graspin/data/default_grasp.toml): the Allegro hand on a ball."""
    return load_grasp_file(default_grasp_path()).grasp
