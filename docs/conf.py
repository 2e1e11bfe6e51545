"""Sphinx configuration of the documentation site (``make docs``).

The site: the markdown pages of ``docs/`` (MyST), the examples gallery (``examples/plot_*.py``,
run at build time by sphinx-gallery) and the API reference (``docs/api``), whose pages
are generated from the numpydoc docstrings of ``ces_env``, ``controllers`` and
``training`` by ``autosummary`` with ``:recursive:``: a new module appears without editing
any page.  Built with warnings as errors::

    python -m sphinx -W --keep-going -b html docs build/docs

Nothing is downloaded: the intersphinx inventories of numpy, scipy, Python, Gymnasium,
stable-baselines3, python-control and matplotlib are small files in ``docs/_inventories``
(written by ``docs/_inventories/make_inventories.py`` from its table), read from disk and
linked to the projects' real documentation URLs.
"""

import os
import sys
import warnings

DOCS = os.path.abspath(os.path.dirname(__file__))
ROOT = os.path.dirname(DOCS)
# the repository root, so that a checkout builds without an installed package
sys.path.insert(0, ROOT)

project = "ces-env"
author = "ces-env contributors"
copyright = "ces-env contributors"  # noqa: A001 (Sphinx's name)

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

templates_path = ["_templates"]
exclude_patterns = ["_build", "_inventories", "**/README.md"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"

# -- MyST (the markdown pages) ----------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
# "#section" links within and between pages
myst_heading_anchors = 3

# -- API reference ----------------------------------------------------------------------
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
# the types of Parameters / Returns link where a target exists (ours or an inventory's)
numpydoc_xref_param_type = True
numpydoc_xref_aliases = {
    # the short names our docstrings use for the libraries' types
    "ndarray": "numpy.ndarray",
    "np.ndarray": "numpy.ndarray",
    "array_like": ":term:`numpy:array_like`",
    "array-like": ":term:`numpy:array_like`",
    "Generator": "numpy.random.Generator",
    "int64": "numpy.int64",
    "float32": "numpy.float32",
    "float64": "numpy.float64",
    "dataclass": "dataclasses.dataclass",
    "np.random.Generator": "numpy.random.Generator",
    "Path": "pathlib.Path",
    "path-like": ":term:`python:path-like object`",
    "file-like": ":term:`python:file-like object`",
    "callable": ":term:`python:callable`",
    "iterable": ":term:`python:iterable`",
    "mapping": ":term:`python:mapping`",
    "sequence": ":term:`python:sequence`",
    "gym.Env": "gymnasium.Env",
    "Env": "gymnasium.Env",
    "Box": "gymnasium.spaces.Box",
    "Figure": "matplotlib.figure.Figure",
    "Axes": "matplotlib.axes.Axes",
    "VecEnv": "stable_baselines3.common.vec_env.VecEnv",
    "VecNormalize": "stable_baselines3.common.vec_env.VecNormalize",
}
# words of the type descriptions that are not types
numpydoc_xref_ignore = {
    "of", "or", "optional", "default", "shape", "to", "the", "a", "an", "and", "in", "with",
    "each", "one", "per", "same", "as", "N", "n", "K", "M", "T", "B", "A", "s", "m",
    "keyword-only", "positional", "subclass", "instance", "spec", "type", "path",
}

# -- intersphinx: local inventories, real URLs (no network at build time) --------------
_INV = os.path.join(DOCS, "_inventories")
intersphinx_mapping = {
    name: (url, os.path.join(_INV, f"{name}.inv"))
    for name, url in {
        "python": "https://docs.python.org/3/",
        "numpy": "https://numpy.org/doc/stable/",
        "scipy": "https://docs.scipy.org/doc/scipy/",
        "matplotlib": "https://matplotlib.org/stable/",
        "gymnasium": "https://gymnasium.farama.org/",
        "sb3": "https://stable-baselines3.readthedocs.io/en/master/",
        "control": "https://python-control.readthedocs.io/en/latest/",
    }.items()
}
intersphinx_timeout = 1

# -- examples gallery (run at build time) ----------------------------------------------
warnings.filterwarnings("ignore", category=UserWarning,
                        message="Matplotlib is currently using agg")
sphinx_gallery_conf = {
    "examples_dirs": os.path.join(ROOT, "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"__init__\.py",
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "write_computation_times": False,
    "show_memory": False,
    "reference_url": {"ces_env": None},
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
}

# -- HTML ------------------------------------------------------------------------------
html_theme = "furo"
html_title = "ces-env"
html_static_path: list[str] = ["_static"]
# MathJax from the repository (docs/_static/mathjax/README.md), not a CDN: the math renders
# offline, as the rest of the site does.
mathjax_path = "mathjax/tex-svg.js"
html_theme_options = {"navigation_with_keys": True}
