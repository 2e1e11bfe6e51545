"""Sphinx configuration of the API reference (``make docs``).

The pages are generated from the numpydoc docstrings of ``ces_env``, ``controllers`` and
``training`` by ``autosummary`` with ``:recursive:``: a new module appears without editing
any page.  Built with warnings as errors::

    python -m sphinx -W --keep-going -b html docs/api build/docs
"""

import os
import sys

# the repository root, so that a checkout builds without an installed package
sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))

project = "ces-env"
author = "ces-env contributors"
copyright = "ces-env contributors"  # noqa: A001 (Sphinx's name)

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
]

templates_path = ["_templates"]
exclude_patterns = ["_build"]

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {
    "members": True,
    "show-inheritance": True,
    # a package's __all__ re-exports names its modules define: document each name once,
    # where it is defined (its module's page), not again on the package's page
    "ignore-module-all": True,
}
autodoc_member_order = "bysource"
# the type hints are in the signatures; the docstrings say the units
autodoc_typehints = "signature"

# numpydoc: one entry per documented member on the module page instead of a member table
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True

html_theme = "alabaster"
html_title = "ces-env API reference"
html_static_path: list[str] = []
