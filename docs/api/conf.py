"""Sphinx configuration of graspin's API reference, generated from the docstrings.

Build: ``python -m sphinx -W -b html docs/api <out>`` (``tests/test_docs.py`` does it, warnings
as errors). The pages document the public namespace ``graspin`` (its ``__all__``); the prose
guides are the Markdown files beside this folder.
"""

import graspin

project = "graspin"
author = "graspin developers"
copyright = "graspin developers"  # noqa: A001 (Sphinx's name)
release = version = graspin.__version__

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon"]

# Google-style docstrings (ruff's pydocstyle convention) only.
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
# "Attributes:" sections as fields of the class, so that a property documented there too is
# not described twice.
napoleon_use_ivar = True
autodoc_default_options = {"members": True, "member-order": "bysource", "show-inheritance": True}
autodoc_typehints = "signature"
autodoc_class_signature = "separated"
# Signatures show the names users write (graspin.Hand), not the modules they live in.
autodoc_typehints_format = "short"
python_use_unqualified_type_names = True

html_theme = "alabaster"
html_static_path: list[str] = []
exclude_patterns = ["_build"]
