"""Sphinx configuration of homatt's documentation site: ``python -m sphinx -W docs docs/_build``.

The pages of ``docs/*.md`` are read by myst-parser, the API reference is generated from the
docstrings by ``_ext/homatt_api.py`` (which also fails the build on a public name without a
docstring), and ``examples/`` is the gallery (sphinx-gallery: the ``plot_*`` scripts run at
build time, the others are shown with the figures they committed).
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import homatt  # noqa: E402

project = "homatt"
author = "the homatt developers"
copyright = "2026, the homatt developers"
release = homatt.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.intersphinx",
    "sphinx.ext.viewcode",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "homatt_api",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "**/chunks", "**/README.md", "auto_examples/**/*.ipynb", "auto_examples/**/*.py",
                    "auto_examples/**/*.zip", "auto_examples/**/*.md5", "auto_examples/**/*.json"]
templates_path = []

# the pages are Markdown as GitHub shows them; $...$ and $$...$$ are rendered math
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
napoleon_google_docstring = False
napoleon_numpy_docstring = True

# Intersphinx without the network: the inventories in _inventories/ list the numpy, scipy and
# Python names homatt's signatures and pages refer to, with their pages on the projects' sites
# (tools/docs_inventories.py writes them), so the build is the same offline and in CI.
intersphinx_mapping = {
    "python": ("https://docs.python.org/3/", str(HERE / "_inventories" / "python.inv")),
    "numpy": ("https://numpy.org/doc/stable/", str(HERE / "_inventories" / "numpy.inv")),
    "scipy": ("https://docs.scipy.org/doc/scipy/", str(HERE / "_inventories" / "scipy.inv")),
}

sphinx_gallery_conf = {
    "examples_dirs": [str(HERE.parent / "examples")],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"__init__\.py|/_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "plot_gallery": "True",
}

html_theme = "furo"
html_title = f"homatt {release}"
html_static_path = []
