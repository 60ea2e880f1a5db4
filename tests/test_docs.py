"""The API reference (docs/api, Sphinx autodoc + napoleon) builds without a warning and is whole."""

import re
import subprocess
import sys
from pathlib import Path

import graspin

API = Path(__file__).resolve().parents[1] / "docs" / "api"


def test_the_api_reference_builds_without_warnings(tmp_path):
    # -W: a docstring that docutils or napoleon cannot read fails here, not on a docs host.
    # -E: a fresh environment, so every page is read again.
    command = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html"]
    out = subprocess.run(
        [*command, str(API), str(tmp_path / "html")], capture_output=True, text=True, check=False
    )
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "html" / "index.html").is_file()


def test_every_public_name_has_its_entry_in_the_api_reference():
    pages = "\n".join(page.read_text() for page in API.glob("*.rst"))
    documented = re.findall(r"^\.\. auto\w+:: graspin\.(\w+)\s*$", pages, flags=re.M)
    assert sorted(documented) == sorted(set(documented)), "a name is documented twice"
    assert set(documented) == set(graspin.__all__)
