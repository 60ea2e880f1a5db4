"""Repository consistency: the package's table of contents and its exception hierarchy."""

import inspect
import subprocess
import sys
import tomllib
from pathlib import Path

import graspin
import graspin.exceptions


def test_all_is_sorted_and_every_name_imports():
    assert list(graspin.__all__) == sorted(graspin.__all__)
    assert len(set(graspin.__all__)) == len(graspin.__all__)
    for name in graspin.__all__:
        assert getattr(graspin, name) is not None, name


def test_all_names_the_fixed_public_api():
    # The names the issue fixes; later issues may add more.
    required = {
        "Hand",
        "Contact",
        "PointContact",
        "SoftFinger",
        "PlanarContact",
        "Grasp",
        "GraspStiffness",
        "GraspinError",
    }
    assert required <= set(graspin.__all__)


def test_version_is_a_dotted_string():
    assert isinstance(graspin.__version__, str)
    parts = graspin.__version__.split(".")
    assert len(parts) >= 2 and all(p.isdigit() for p in parts[:2])


def test_every_public_exception_derives_from_graspin_error():
    errors = [
        cls
        for _, cls in inspect.getmembers(graspin.exceptions, inspect.isclass)
        if issubclass(cls, BaseException) and cls.__module__ == "graspin.exceptions"
    ]
    assert len(errors) >= 8
    for cls in errors:
        if issubclass(cls, Warning):
            assert issubclass(cls, UserWarning), cls
        else:
            assert issubclass(cls, graspin.GraspinError), cls
    exported = [getattr(graspin, n) for n in graspin.__all__]
    for cls in errors:
        assert cls in exported, f"{cls.__name__} is not exported by graspin"


def test_import_does_not_load_optional_heavy_dependencies():
    code = "import sys, graspin; print(any(m.startswith('matplotlib') for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _public_callables():
    """(name, function) for every public function, method and property of ``graspin.__all__``."""
    for name in graspin.__all__:
        obj = getattr(graspin, name)
        if inspect.isfunction(obj):
            yield name, obj
        elif inspect.isclass(obj) and not issubclass(obj, BaseException):
            for attr, member in vars(obj).items():
                if attr.startswith("_") and attr != "__init__":
                    continue
                if isinstance(member, (classmethod, staticmethod)):
                    member = member.__func__
                elif isinstance(member, property):
                    member = member.fget
                if inspect.isfunction(member):
                    yield f"{name}.{attr}", member


def test_every_public_callable_is_fully_annotated():
    # py.typed promises type checkers an annotated API: every parameter and every return
    # (``__init__`` returns None, which PEP 484 lets it leave out).
    missing = []
    for qualname, function in _public_callables():
        signature = inspect.signature(function)
        bare = [
            p.name
            for p in signature.parameters.values()
            if p.name not in ("self", "cls") and p.annotation is inspect.Parameter.empty
        ]
        if bare:
            missing.append(f"{qualname}: parameters {', '.join(bare)}")
        if function.__name__ != "__init__" and signature.return_annotation is signature.empty:
            missing.append(f"{qualname}: return")
    assert not missing, "not annotated:\n" + "\n".join(missing)


def test_the_package_ships_its_py_typed_marker():
    assert (Path(graspin.__file__).parent / "py.typed").is_file()



def test_every_subpackage_is_installed():
    """Pyproject lists every folder of the source tree's graspin/ that holds modules.

    A plain install ships only the listed packages: a new room missing there still imports in
    an editable install, and only a fresh ``pip install .`` finds out.
    """
    repo = Path(__file__).resolve().parents[1]
    pyproject = tomllib.loads((repo / "pyproject.toml").read_text())
    listed = set(pyproject["tool"]["setuptools"]["packages"])
    source = repo / "graspin"
    found = {
        ".".join(("graspin", *p.parent.relative_to(source).parts))
        for p in source.rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    assert found - listed == set()
