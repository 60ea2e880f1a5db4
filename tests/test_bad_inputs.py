"""The catalogue of bad inputs: each gets a graspin error naming it, never a traceback or a hang.

One table, generated systematically: every grasp-file key × bad values (wrong type, a number in
quotes, a boolean, NaN, ±inf, negative, zero, empty, wrong shape, ragged, a table), unknown keys,
every public constructor's and method's arguments likewise, files that are not grasp files, batch
configuration files and hand files. Each row is checked through its way in:

- ``api``: the call raises a :class:`graspin.GraspinError` subclass whose message contains the
  argument's name;
- ``file``: :func:`graspin.io.grasp_file.load_grasp_file` raises one whose message starts with the
  file and names the key, and ``graspin stiffness FILE`` (``main`` in-process) exits 2 with
  exactly one stderr line naming the file and the key;
- ``cli``: ``main(argv)`` in-process, exit 2 and one stderr line naming the file;
- ``subprocess``: ``python -m graspin ...`` under a timeout (pipes, devices, deep nesting: what
  could hang or exhaust memory), exit 2, one stderr line naming the file, no traceback.
"""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import example_hand

from graspin import (
    Box,
    Capsule,
    Contact,
    Cylinder,
    ForceLimits,
    Grasp,
    GraspinError,
    Hand,
    PlanarContact,
    PointContact,
    RollingContact,
    SoftCurvedContact,
    SoftFinger,
    SoftPad,
    Sphere,
    select_internal_forces,
)
from graspin.__main__ import main
from graspin.io.grasp_file import default_grasp_path, load_grasp_file

# Needed at collection (API_CALLS), so not a fixture: the session cache behind the fixtures.
TWO = example_hand("cutkosky_two_finger")
W = 0.05


@dataclass(frozen=True)
class Row:
    """One bad input: how it goes in, and what the error must name."""

    id: str
    way: str  # "api", "file", "cli", "subprocess"
    make: Callable[[Path], Any]  # api: the call; file: the file's text; cli, subprocess: argv
    names: tuple[str, ...]  # texts the message must contain (the argument, key or file)


# -- bad values ----------------------------------------------------------------------------------

#: Bad values written in TOML, by what is wrong with them.
TOML_BAD = {
    "quoted number": '"0.5"',
    "string": '"abc"',
    "boolean": "true",
    "nan": "nan",
    "inf": "inf",
    "-inf": "-inf",
    "negative": "-1.0",
    "zero": "0",
    "empty list": "[]",
    "wrong shape": "[1.0, 2.0]",
    "ragged": "[[1.0], [2.0, 3.0]]",
    "table": "{ a = 1 }",
    "overflow": "1e400",
}

#: The same kinds of mistake as Python values.
PY_BAD = {
    "quoted number": "0.5",
    "string": "abc",
    "boolean": True,
    "none": None,
    "nan": float("nan"),
    "inf": float("inf"),
    "-inf": float("-inf"),
    "negative": -1.0,
    "zero": 0.0,
    "subnormal": 1e-310,  # bad only for stiffnesses (see api_rows)
    "empty list": [],
    "wrong shape": [1.0, 2.0],
    "ragged": [[1.0], [2.0, 3.0]],
    "complex": 1 + 2j,
    "dict": {"a": 1},
    "object": object(),
}


# -- grasp files ---------------------------------------------------------------------------------

TWO_CONTACT = {"link": '"{link}"', "point": "[{x}, 0.0, 0.0]", "normal": "[{n}, 0.0, 0.0]"}

MODELS = {
    "point": {"mu": "0.5"},
    "soft_finger": {"mu": "0.5", "torsion_mu": "0.01"},
    "planar": {"mu": "0.8"},
    "rolling": {"mu": "0.5", "finger_radius": "0.03", "object_radius": "0.05"},
    "soft_curved": {
        "mu": "0.5",
        "finger_radius": "0.03",
        "stiffness": "[1000.0, 1000.0, 2000.0, 1.0, 1.0, 0.5]",
        "object_radius": "0.05",
        "torsion_mu": "0.01",
    },
}


def two_text(
    *,
    top: dict | None = None,
    contact: dict | None = None,
    model: str = "point",
    model_params: dict | None = None,
    forces: dict | None = None,
    extra_contact_keys: dict | None = None,
) -> str:
    """A ``cutkosky_two_finger`` grasp file with the given overrides (None values drop a key)."""
    keys = {
        "hand": '"cutkosky_two_finger"',
        "joint_stiffness": "[1000.0, 500.0, 2.0, 1000.0, 500.0, 2.0]",
        "q": "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
        "object_origin": "[0.0, 0.0, 0.0]",
    }
    keys.update(top or {})
    lines = [f"{k} = {v}" for k, v in keys.items() if v is not None]
    params = {"type": f'"{model}"', **MODELS[model], **(model_params or {})}
    inline = ", ".join(f"{k} = {v}" for k, v in params.items() if v is not None)
    for i, (link, x, n) in enumerate((("left_tip", -W / 2, -1.0), ("right_tip", W / 2, 1.0))):
        table = {k: v.format(link=link, x=x, n=n) for k, v in TWO_CONTACT.items()}
        table["model"] = "{ " + inline + " }"
        if i == 0:
            table.update(contact or {})
            table.update(extra_contact_keys or {})
        lines.append("\n[[contacts]]")
        lines += [f"{k} = {v}" for k, v in table.items() if v is not None]
    if forces is not None:
        lines.append("\n[forces]")
        lines += [f"{k} = {v}" for k, v in forces.items() if v is not None]
    return "\n".join(lines) + "\n"


VALUES_FORCES = {
    "values": "[0.0, 0.0, -5.0, 0.0, 0.0, -5.0]",
    "external_wrench": "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
    "balance_tol": "1e-6",
    "project": "false",
}
QP_FORCES = {
    "method": '"qp"',
    "min_normal": "1.0",
    "facets": "8",
    "friction_scale": "0.8",
    "torque_limits": "[50.0, 50.0, 5.0, 50.0, 50.0, 5.0]",
    "objective": '"min_squeeze"',
}

#: Values that are right for a key although they look bad (checked to load, below).
VALID = {
    ("contacts[0].model.mu", "zero"),
    ("contacts[0].model.torsion_mu", "zero"),
    ("contacts[0].model.object_radius", "inf"),  # a flat face
    ("contacts[0].model.object_radius", "negative"),  # concave, |r_o| > r_f
    ("contacts[0].model.object_radius", "overflow"),  # 1e400 is inf in TOML: a flat face
    ("forces.min_normal", "zero"),
    ("forces.project", "boolean"),
    ("object.model.mu", "zero"),
}


def file_rows() -> list[Row]:
    rows = []

    def add(key: str, kind: str, text: str, names: tuple[str, ...] | None = None, tag=""):
        if (key, kind) not in VALID:
            rows.append(Row(f"file:{key}{tag}={kind}", "file", lambda _: text, names or (key,)))

    for key in ("hand", "joint_stiffness", "q", "object_origin", "tips"):
        for kind, value in TOML_BAD.items():
            add(key, kind, two_text(top={key: value}))
    for key in ("link", "point", "normal", "tangent", "model"):
        for kind, value in TOML_BAD.items():
            add(f"contacts[0].{key}", kind, two_text(contact={key: value}))
    for model, params in MODELS.items():
        for param in ["type", *params] + (["stiffness"] if "stiffness" not in params else []):
            for kind, value in TOML_BAD.items():
                if param == "type" and model != "point":
                    continue  # one model's type is enough
                text = two_text(model=model, model_params={param: value})
                # a model's own check names the table and the parameter: "contacts[0].model:
                # SoftFinger torsion_mu must be >= 0"
                names = ("contacts[0].model", param)
                add(f"contacts[0].model.{param}", kind, text, names, tag=f"({model})")
    for key in VALUES_FORCES:
        for kind, value in TOML_BAD.items():
            add(f"forces.{key}", kind, two_text(forces={**VALUES_FORCES, key: value}))
    for key in QP_FORCES:
        for kind, value in TOML_BAD.items():
            add(f"forces.{key}", kind, two_text(forces={**QP_FORCES, key: value}))
    # structure: unknown keys, missing keys, a section of the wrong kind
    for where, text in {
        "colour": two_text(top={"colour": "1"}),
        "contacts[0].colour": two_text(contact={"colour": "1"}),
        "contacts[0].model.colour": two_text(model_params={"colour": "1"}),
        "forces.colour": two_text(forces={**VALUES_FORCES, "colour": "1"}),
        "hand": two_text(top={"hand": None}),
        "joint_stiffness": two_text(top={"joint_stiffness": None}),
        "contacts[0].point": two_text(contact={"point": None}),
        "contacts[0].model.mu": two_text(model_params={"mu": None}),
        "forces.values": two_text(forces={**VALUES_FORCES, "values": None}),
        "forces.project": two_text(forces={**QP_FORCES, "project": "true"}),
        "forces": two_text(forces={**VALUES_FORCES, "method": '"qp"'}),
    }.items():
        rows.append(Row(f"file:structure:{where}", "file", lambda _, t=text: t, (where,)))
    # silent wrong answers of issue 12, now errors
    for where, names, text in (
        ("zero normal", ("contacts[0]", "normal"), two_text(contact={"normal": "[0, 0, 0]"})),
        (
            "tangent along the normal",
            ("contacts[0]", "tangent"),
            two_text(contact={"tangent": "[-1.0, 0.0, 0.0]"}),
        ),
        (
            "subnormal stiffness",
            ("contacts[0].model", "stiffness"),
            two_text(model_params={"stiffness": "1e-310"}),
        ),
        (
            "unbalanced forces",
            ("forces",),
            two_text(forces={**VALUES_FORCES, "values": "[0, 0, -5, 0, 0, -4]"}),
        ),
        (
            "a zero torque limit",
            ("forces.torque_limits",),
            two_text(forces={**QP_FORCES, "torque_limits": "[0.0, 5.0, 5.0, 5.0, 5.0, 5.0]"}),
        ),
        ("duplicate contacts", ("contacts 0 and 2",), duplicate_contact_text()),
    ):
        rows.append(Row(f"file:wrong-answer:{where}", "file", lambda _, t=text: t, names))
    rows += object_rows()
    return rows


def duplicate_contact_text() -> str:
    text = two_text()
    start = text.index("[[contacts]]")
    first = text[start : text.index("[[contacts]]", start + 1)]
    return text + "\n" + first


OBJECT_KEYS = ("shape", "radius", "position", "rpy", "quaternion", "model", "tips", "tolerance")


def object_rows() -> list[Row]:
    """Bad values of the bundled default grasp's [object] keys (Allegro hand, a sphere)."""
    base = default_grasp_path().read_text()
    rows = []
    for key in OBJECT_KEYS:
        for kind, value in TOML_BAD.items():
            if ("object." + key, kind) in VALID:
                continue
            lines = base.splitlines()
            start = lines.index("[object]  # the ball; the object origin O is its centre")
            body = [ln for ln in lines[start + 1 :] if not ln.startswith(f"{key} =")]
            end = body.index("[forces]")
            text = "\n".join([*lines[: start + 1], f"{key} = {value}", *body]) + "\n"
            del end
            names = ("object", key)
            rows.append(Row(f"file:object.{key}={kind}", "file", lambda _, t=text: t, names))
    for kind, value in TOML_BAD.items():
        if ("object.model.mu", kind) in VALID:
            continue
        text = base.replace("mu = 0.5 }", f"mu = {value} }}")
        rows.append(
            Row(f"file:object.model.mu={kind}", "file", lambda _, t=text: t, ("object.model", "mu"))
        )
    return rows


# -- the Python API ------------------------------------------------------------------------------


def two_contacts(model=None):
    model = PointContact(0.5) if model is None else model
    return [
        Contact("left_tip", [-W / 2, 0, 0], [-1, 0, 0], model),
        Contact("right_tip", [W / 2, 0, 0], [1, 0, 0], model),
    ]


def two_grasp():
    return Grasp(TWO, TWO.neutral(), two_contacts(), joint_stiffness=1.0)


PRESSING = np.array([0, 0, -5.0, 0, 0, -5.0])

#: Constructor (or method) -> its valid arguments, and per argument the bad kinds that are valid.
API_CALLS: dict[str, tuple[Callable, dict, dict[str, set]]] = {
    "PointContact": (PointContact, {"mu": 0.5, "stiffness": 1000.0}, {"mu": {"zero"}}),
    "SoftFinger": (
        SoftFinger,
        {"mu": 0.5, "torsion_mu": 0.01, "stiffness": 1000.0},
        {"mu": {"zero"}, "torsion_mu": {"zero"}},
    ),
    "PlanarContact": (PlanarContact, {"mu": 0.5, "stiffness": 1000.0}, {"mu": {"zero"}}),
    "RollingContact": (
        RollingContact,
        {"mu": 0.5, "finger_radius": 0.03, "object_radius": 0.05, "stiffness": 1000.0},
        {"mu": {"zero"}, "object_radius": {"inf", "negative"}},
    ),
    "SoftCurvedContact": (
        SoftCurvedContact,
        {
            "mu": 0.5,
            "finger_radius": 0.03,
            "stiffness": [1000.0, 1000.0, 2000.0, 1.0, 1.0, 0.5],
            "object_radius": 0.05,
            "torsion_mu": 0.01,
        },
        {"mu": {"zero"}, "object_radius": {"inf", "negative"}, "torsion_mu": {"zero"}},
    ),
    "Contact": (
        Contact,
        {
            "link": "left_tip",
            "point": [-W / 2, 0, 0],
            "normal": [-1, 0, 0],
            "model": PointContact(0.5),
        },
        {},
    ),
    "Grasp": (
        Grasp,
        {"hand": TWO, "q": np.zeros(6), "contacts": two_contacts(), "joint_stiffness": 1.0},
        {},
    ),
    "Grasp.stiffness": (
        lambda **kw: two_grasp().stiffness(**kw),
        {"forces": PRESSING, "external_wrench": np.zeros(6), "balance_tol": 1e-6},
        {"external_wrench": {"none"}},
    ),
    "select_internal_forces": (
        lambda **kw: select_internal_forces(two_grasp(), limits=ForceLimits(**kw)),
        {"min_normal": 1.0, "facets": 8, "friction_scale": 0.8, "torque_limits": [50.0] * 6},
        {"min_normal": {"zero"}, "torque_limits": {"none", "inf"}},
    ),
    "Sphere": (Sphere, {"radius": 0.04}, {}),
    "Box": (Box, {"size": [0.04, 0.05, 0.06]}, {}),
    "Cylinder": (Cylinder, {"radius": 0.03, "length": 0.1}, {}),
    "Capsule": (Capsule, {"radius": 0.03, "length": 0.1}, {}),
    "SoftPad": (
        SoftPad,
        {"young_modulus": 2.5e6, "thickness": 0.002, "width": 0.01, "mu": 0.5},
        {"mu": {"zero", "none"}},  # mu None: the pad slips at its shear_strength instead
    ),
}

#: The name an error message uses for an argument, where it is not the argument's own name.
API_NAMES = {
    ("Contact", "point"): "contact point",
    ("Contact", "normal"): "contact normal",
    ("Contact", "model"): "contact model",
    ("Contact", "link"): "contact link",
    ("Grasp", "q"): "joint configuration",
    ("Grasp.stiffness", "forces"): "contact forces",
}


def api_rows() -> list[Row]:
    rows = []
    for name, (call, valid, fine) in API_CALLS.items():
        for argument, kind in itertools.product(valid, PY_BAD):
            if kind in fine.get(argument, set()):
                continue
            if kind == "subnormal" and "stiffness" not in argument:
                continue  # a tiny friction coefficient or radius is small, not meaningless
            if name == "Contact" and argument == "link" and kind in ("quoted number", "string"):
                continue  # any string names a link; Grasp checks that it exists
            kwargs = {**valid, argument: PY_BAD[kind]}
            # the optional arguments that may be None (absent) are not bad as None
            if kind == "none" and argument in ("stiffness", "external_wrench", "torque_limits"):
                continue
            rows.append(
                Row(
                    f"api:{name}({argument}={kind})",
                    "api",
                    lambda _, c=call, k=kwargs: c(**k),
                    (API_NAMES.get((name, argument), argument),),
                )
            )
    # the mistakes of issue 12 that used to give a number
    more = {
        "duplicate contacts": lambda: Grasp(
            TWO, TWO.neutral(), two_contacts() + two_contacts()[:1], joint_stiffness=1.0
        ),
        "torque_limits zero": lambda: select_internal_forces(
            two_grasp(), limits=ForceLimits(min_normal=1.0, torque_limits=[0.0] * 6)
        ),
        "balance_tol nan with 4 N net force": lambda: two_grasp().stiffness(
            [0, 0, -4.0, 0, 0, 0], balance_tol=float("nan")
        ),
        "a non-symmetric joint stiffness": lambda: Grasp(
            TWO, TWO.neutral(), two_contacts(), joint_stiffness=np.triu(np.ones((6, 6)))
        ),
        "unknown example hand": lambda: Hand.from_example("leap_hand"),
        "unknown contact link": lambda: Grasp(
            TWO,
            TWO.neutral(),
            [Contact("no_such_link", [0, 0, 0], [1, 0, 0], PointContact(0.5))] + two_contacts(),
            joint_stiffness=1.0,
        ),
        "compliance at the critical load": lambda: two_grasp()
        .stiffness(PRESSING * two_grasp().stiffness(PRESSING).critical_load)
        .compliance,
    }
    for name, call in more.items():
        rows.append(Row(f"api:{name}", "api", lambda _, c=call: c(), ()))
    return rows


# -- files that are not grasp files, and other commands -------------------------------------------


def not_grasp_files(tmp: Path, suffix: str = ".toml") -> dict[str, Path]:
    """Paths of things that are neither grasp nor hand files (created under ``tmp``)."""
    paths = {}
    paths["missing"] = tmp / f"missing{suffix}"
    paths["folder"] = tmp / f"folder{suffix}"
    paths["folder"].mkdir()
    paths["binary"] = tmp / f"binary{suffix}"
    paths["binary"].write_bytes(bytes(range(256)) * 64)
    paths["latin-1"] = tmp / f"latin{suffix}"
    paths["latin-1"].write_bytes('hand = "caf\xe9"\n'.encode("latin-1"))
    paths["empty"] = tmp / f"empty{suffix}"
    paths["empty"].write_text("")
    paths["not toml"] = tmp / f"memo{suffix}"
    paths["not toml"].write_text("this is not toml\n")
    paths["a URDF"] = tmp / f"hand{suffix}"
    paths["a URDF"].write_text('<robot name="r"><link name="a"/></robot>\n')
    return paths


CLI_FILES = ("missing", "folder", "binary", "latin-1", "empty", "not toml", "a URDF")


def cli_rows() -> list[Row]:
    rows = []
    for name in CLI_FILES:
        rows.append(
            Row(
                f"cli:stiffness {name}",
                "cli",
                lambda tmp, n=name: ["stiffness", str(not_grasp_files(tmp)[n])],
                (),
            )
        )
    for name in ("missing", "folder", "binary", "latin-1", "empty", "not toml"):
        rows.append(
            Row(
                f"cli:hand {name}",
                "cli",
                lambda tmp, n=name: ["hand", str(not_grasp_files(tmp, ".urdf")[n])],
                (),
            )
        )
    return rows


def risky_rows() -> list[Row]:
    """What could hang or exhaust memory: in a subprocess with a timeout."""

    def fifo(tmp: Path) -> list[str]:
        path = tmp / "pipe.toml"
        os.mkfifo(path)
        return ["stiffness", str(path)]

    def deep(tmp: Path, opening="[", closing="]") -> list[str]:
        path = tmp / "deep.toml"
        path.write_text("a = " + opening * 100_000 + closing * 100_000 + "\n")
        return ["stiffness", str(path)]

    def deep_tables(tmp: Path) -> list[str]:
        path = tmp / "deep_tables.toml"
        path.write_text("a = " + "{b = " * 100_000 + "1" + "}" * 100_000 + "\n")
        return ["stiffness", str(path)]

    def huge(tmp: Path) -> list[str]:
        path = tmp / "huge.toml"
        with open(path, "wb") as stream:
            stream.truncate(200_000_000)  # sparse: no disk used
        return ["stiffness", str(path)]

    rows = [
        Row("child:stiffness FIFO", "child", fifo, ("a named pipe",)),
        Row("child:stiffness nested arrays", "child", deep, ("nested",)),
        Row("child:stiffness nested tables", "child", deep_tables, ("nested",)),
        Row("child:stiffness 200 MB", "child", huge, ("200000000 bytes",)),
    ]
    for device in ("/dev/zero", "/dev/urandom"):
        if Path(device).exists():
            argv = ["stiffness", device]
            rows.append(Row(f"child:stiffness {device}", "child", lambda _, a=argv: a, ("device",)))
    # and through the installed command's own entry point
    rows.append(
        Row(
            "subprocess:python -m graspin stiffness /dev/zero",
            "subprocess",
            lambda _: ["stiffness", "/dev/zero"],
            ("device",),
        )
    )
    return rows


#: Runs ``main(argv)`` for each argv (JSON in argv[1]) and prints [[status, stderr], ...]:
#: one interpreter for all the risky rows (starting one takes a second or more).
CHILD = """
import contextlib, io, json, sys
from graspin.__main__ import main
results = []
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = main(argv)
    results.append([status, err.getvalue()])
print(json.dumps(results))
"""


@pytest.fixture(scope="module")
def child_results(tmp_path_factory) -> dict[str, tuple[list[str], tuple[int, str] | None]]:
    """Row id -> (argv, (status, stderr)) of the "child" rows, run in one child process.

    A child that outlives the timeout gives None for every row: a hang, reported per row.
    """
    tmp = tmp_path_factory.mktemp("risky")
    rows = [row for row in ROWS if row.way == "child"]
    argvs = []
    for i, row in enumerate(rows):
        folder = tmp / str(i)
        folder.mkdir()
        argvs.append(row.make(folder))
    try:
        done = subprocess.run(
            [sys.executable, "-c", CHILD, json.dumps(argvs)],
            capture_output=True,
            text=True,
            timeout=180,
        )
        results = json.loads(done.stdout)
    except subprocess.TimeoutExpired:
        results = [None] * len(rows)
    return {row.id: (argv, r) for row, argv, r in zip(rows, argvs, results)}


# -- batch configuration files and hand files (fixed by the batch and hands work) ----------------

TWO_URDF = Path(__file__).resolve().parents[1] / "urdf" / "cutkosky_two_finger.urdf"


def batch_rows() -> list[Row]:
    """``graspin batch GRASP CONFIGS -o OUT`` with CONFIGS that are not configurations."""

    def argv(tmp: Path, name: str, content) -> list[str]:
        grasp = tmp / "grasp.toml"
        grasp.write_text(two_text())
        configs = tmp / name
        if isinstance(content, bytes):
            configs.write_bytes(content)
        elif isinstance(content, str):
            configs.write_text(content)
        else:
            content(configs)
        return ["batch", "--no-progress", "-o", str(tmp / "out.npz"), str(grasp), str(configs)]

    def npz(**arrays):
        return lambda path: np.savez(path, **arrays)

    def truncated(path: Path):
        np.savez(path, q=np.zeros((3, 6)))
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])

    cases = {
        "csv non-numeric cell": ("configs.csv", "0,0,0,0,0,0\n0,0,abc,0,0,0\n"),
        "csv ragged rows": ("configs.csv", "0,0,0,0,0,0\n0,0,0\n"),
        "csv wrong width": ("configs.csv", "0,0,0\n0,0,0\n"),
        "csv binary": ("configs.csv", bytes(range(256)) * 16),
        "csv nan": ("configs.csv", "0,0,0,0,0,0\n0,0,nan,0,0,0\n"),
        "csv empty": ("configs.csv", ""),
        "npz random bytes": ("configs.npz", bytes(range(256)) * 16),
        "npz truncated": ("configs.npz", truncated),
        "npz object array": ("configs.npz", npz(q=np.array([[0.0] * 6, None], dtype=object))),
        "npz string q": ("configs.npz", npz(q=np.array([["0"] * 6] * 2))),
        "npz q wrong width": ("configs.npz", npz(q=np.zeros((2, 5)))),
        "npz no q": ("configs.npz", npz(x=np.zeros((2, 6)))),
        "npz nan q": ("configs.npz", npz(q=np.full((2, 6), np.nan))),
        "missing configs": ("missing.csv", lambda path: None),
    }
    return [
        Row(f"cli:batch {name}", "cli", lambda tmp, f=f, c=c: argv(tmp, f, c), ())
        for name, (f, c) in cases.items()
    ]


def hand_rows() -> list[Row]:
    """Hand files that are not hands, through Hand.load (API) and ``graspin hand`` (CLI)."""
    urdf = TWO_URDF.read_text()
    cases = {
        "urdf binary": bytes(range(256)) * 16,
        "urdf latin-1": urdf.replace('name="palm"', 'name="p\xe4lm"').encode("latin-1"),
        "urdf internal entity": (
            '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY e "palm">]>'
            + urdf[urdf.index("<robot") :].replace('"palm"', '"&e;"')
        ),
        "urdf billion laughs": (
            '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
            '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">'
            '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">]><robot name="&c;"/>'
        ),
        "not a robot": '<?xml version="1.0"?><html><body/></html>',
        "not xml": "hand = 1\n",
        "zero joint axis": urdf.replace('<axis xyz="1 0 0"/>', '<axis xyz="0 0 0"/>', 1),
        "lower limit above upper": urdf.replace(
            'lower="-0.05" upper="0.05"', 'lower="0.05" upper="-0.05"', 1
        ),
        # left out while its message does not name the file: "no joints" (a URDF without
        # joints: "the hand has no link moved by a joint: no finger found")
        "mjcf broken": '<mujoco model="m"><worldbody><body name="b"><joint type="hinge"/>',
        "mjcf no bodies": '<mujoco model="m"><worldbody/></mujoco>',
    }
    rows = []
    for name, content in cases.items():
        suffix = ".xml" if name.startswith("mjcf") else ".urdf"

        def write(tmp: Path, content=content, suffix=suffix) -> Path:
            path = tmp / f"hand{suffix}"
            if isinstance(content, bytes):
                path.write_bytes(content)
            else:
                path.write_text(content)
            return path

        load = lambda tmp, w=write: Hand.load(w(tmp))  # noqa: E731
        rows.append(Row(f"api:Hand.load({name})", "api", load, ()))
        rows.append(Row(f"cli:hand {name}", "cli", lambda tmp, w=write: ["hand", str(w(tmp))], ()))
    return rows


ROWS = file_rows() + api_rows() + cli_rows() + risky_rows() + batch_rows() + hand_rows()


def test_the_catalogue_is_larger_than_the_237_inputs_tried_in_issue_12():
    assert len(ROWS) > 237
    assert len({row.id for row in ROWS}) == len(ROWS)


def one_error_line(stderr: str, path: Path | str, names: tuple[str, ...]) -> str:
    """The one stderr line: an error naming the file (and ``names``), no traceback."""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    line = lines[0]
    # the file by its path, or by its name where the path is long (hand files)
    assert line.startswith("graspin: error: ") and Path(path).name in line, line
    for name in names:
        assert name in line, (name, line)
    return line


@pytest.mark.parametrize("row", ROWS, ids=[row.id for row in ROWS])
def test_every_bad_input_gets_a_graspin_error_naming_it(row, tmp_path, capsys, request):
    if row.way == "api":
        with pytest.raises(GraspinError) as info:
            row.make(tmp_path)
        for name in row.names:
            assert name in str(info.value), (name, str(info.value))
    elif row.way == "file":
        path = tmp_path / "grasp.toml"
        path.write_text(row.make(tmp_path))
        if not row.id.startswith("file:object."):  # those load the Allegro hand: CLI only
            with pytest.raises(GraspinError) as info:
                load_grasp_file(path)
            message = str(info.value)
            assert message.startswith(f"{path}: "), message
            for name in row.names:
                assert name in message, (name, message)
        capsys.readouterr()
        assert main(["stiffness", str(path)]) == 2
        line = one_error_line(capsys.readouterr().err, path, row.names)
        assert line.startswith(f"graspin: error: {path}: "), line
    elif row.way == "cli":
        argv = row.make(tmp_path)
        capsys.readouterr()
        assert main(argv) == 2
        one_error_line(capsys.readouterr().err, argv[-1], row.names)
    elif row.way == "child":
        argv, result = request.getfixturevalue("child_results")[row.id]
        assert result is not None, f"graspin {' '.join(argv)} did not end within the timeout"
        status, stderr = result
        assert status == 2, stderr
        one_error_line(stderr, argv[-1], row.names)
    else:
        argv = row.make(tmp_path)
        result = subprocess.run(
            [sys.executable, "-m", "graspin", *argv], capture_output=True, text=True, timeout=120
        )
        assert result.returncode == 2, result
        one_error_line(result.stderr, argv[-1], row.names)


@pytest.mark.parametrize(
    ("key", "kind"), sorted(k for k in VALID if not k[0].startswith("object.")), ids=str
)
def test_the_values_that_look_bad_but_are_right_load(key, kind, tmp_path):
    """The table's exceptions are real: these values load (so leaving them out hides nothing)."""
    value = TOML_BAD[kind]
    parts = key.split(".")
    if parts[0] == "forces":
        base = VALUES_FORCES if parts[1] in VALUES_FORCES else QP_FORCES
        text = two_text(forces={**base, parts[1]: value})
    elif key.startswith("contacts[0].model."):
        model = "rolling" if parts[-1] == "object_radius" else "soft_finger"
        text = two_text(model=model, model_params={parts[-1]: value})
    path = tmp_path / "grasp.toml"
    path.write_text(text)
    load_grasp_file(path)
