"""Sphinx configuration of the slipcas documentation.

Build (from the repository root)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html            # runs the gallery
    python -m sphinx -W --keep-going -b html -D plot_gallery=0 docs OUT       # fast, no examples run

The API pages (``docs/api/``), the gallery (``docs/auto_examples/``) and the figures of
the conventions page (``docs/figures/*.png``, drawn by ``docs/figures/make_figures.py``)
are generated at build time and are not committed.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import slipcas  # noqa: E402  (the installed package: ``pip install -e ".[docs]"``)

project = "slipcas"
author = "the slipcas developers"
copyright = "the slipcas developers, MIT licence"  # noqa: A001
release = slipcas.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "slipcas_docs",  # docs/_ext/slipcas_docs.py: figures, example titles, SystemExit
]

templates_path = ["_templates"]
exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.py", "auto_examples/*.ipynb",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5"]
root_doc = "index"
smartquotes = False  # keep "--out" and quotes as typed: this is a manual of commands
default_role = "literal"  # `x` in prose is code, as in the README it came from
nitpicky = False

# ---------------------------------------------------------------- autodoc / autosummary
autosummary_generate = True
# Every object is documented once, in the module that defines it (a module's page lists
# what it defines, not what it re-exports); the API page's export tables
# (api_exports.inc, written by docs/_ext/slipcas_docs.py) map each public name of the
# three packages, e.g. ``slipcas.Slip``, to that page.
autosummary_ignore_module_all = True
autosummary_imported_members = False
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types and units
autodoc_mock_imports: list[str] = []
add_module_names = False

# ---------------------------------------------------------------- numpydoc
numpydoc_show_class_members = False  # members are listed by the class template instead
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()
numpydoc_attributes_as_param_list = True

# ---------------------------------------------------------------- gallery
# The examples are plain scripts (``python examples/x.py`` works as it is); every file is
# executed (filename_pattern matches all), headless, with its output written to a
# temporary folder given on its command line, and the PNGs it writes shown on its page.
sphinx_gallery_conf = {
    "examples_dirs": [str(HERE.parent / "examples")],
    "gallery_dirs": ["auto_examples"],
    # needed by the landing page's minigallery (which names its examples by file)
    "backreferences_dir": "gen_modules/backreferences",
    "filename_pattern": r".*\.py$",
    "ignore_pattern": r"__init__\.py",
    "reset_argv": "slipcas_docs.example_argv",
    "image_scrapers": ("slipcas_docs.png_scraper",),
    "reset_modules": ("slipcas_docs.close_figures",),
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
    "show_memory": False,
    "min_reported_time": 1,
    "capture_repr": (),
    "matplotlib_animations": False,
    "write_computation_times": False,
    # an example whose source did not change is not run again, unless this is set (the
    # slow docs test sets it, so that every example runs)
    "run_stale_examples": os.environ.get("SLIPCAS_DOCS_RUN_ALL_EXAMPLES") == "1",
}

# ---------------------------------------------------------------- html
html_theme = "alabaster"
html_static_path = ["_static"]
html_css_files = ["slipcas.css"]
html_title = f"slipcas {release}"
html_theme_options = {
    "description": "Spring-mass hoppers on CasADi: return maps, deadbeat and adaptive "
                   "control, identification, C export",
    "fixed_sidebar": True,
    "page_width": "1180px",
    "sidebar_width": "250px",
    "show_relbars": True,
}
html_sidebars = {"**": ["about.html", "navigation.html", "relations.html", "searchbox.html"]}
html_show_sourcelink = False
