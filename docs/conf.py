"""Sphinx configuration of the wmr documentation (``pip install -e ".[docs]"``, then
``sphinx-build -W --keep-going -b html docs OUTDIR``; CI runs exactly that, .ci/run).

The pages are the Markdown files beside this one (MyST); the API reference is generated from
the package's docstrings (Google style with Sphinx roles: autodoc + napoleon) by autosummary's
recursive module discovery, so a module moved between subpackages needs no edit here; the
scenario file reference and the measured tables are generated at build time (docs/_ext).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))  # the build-time generators (scenario keys, tables)
sys.path.insert(0, str(HERE.parent))  # this checkout's wmr, ahead of any installed copy
os.environ.setdefault("MUJOCO_GL", "egl")  # importing wmr.render must not need a display

import wmr  # noqa: E402

project = "wmr"
author = "the wmr authors"
copyright = "the wmr authors"  # no year: the build is the same whenever it runs
release = version = getattr(wmr, "__version__", "0.1.0")

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "sphinx_gallery.gen_gallery",
    "wmr_docs",  # docs/_ext/wmr_docs.py: the scenario reference and the measured tables
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# leaderboard/: generated tables that evaluate.md shows spliced in (scripts/leaderboard_docs.py)
exclude_patterns = ["_build", "_templates", "data", "leaderboard", "Thumbs.db", ".DS_Store"]
templates_path = ["_templates"]
html_theme = "furo"
html_title = "wmr"

# -- MyST ------------------------------------------------------------------------------------
# colon_fence: ::: directives; substitution: {{ name }} filled from generated data (wmr_docs);
# heading anchors so that the pages' [text](page.md#section) links resolve.
myst_enable_extensions = ["colon_fence", "substitution", "dollarmath"]
myst_heading_anchors = 3

# -- API reference ---------------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False  # a name re-exported by a package is documented once
# ignore-module-all: a package's __all__ re-exports names defined elsewhere; each name is
# documented once, in the module that defines it. undoc-members: the module constants that
# the docstrings cite (a registry, a tuple of choices) have a comment, not a docstring.
autodoc_default_options = {
    "members": True,
    "undoc-members": True,
    "show-inheritance": True,
    "ignore-module-all": True,
}
autodoc_member_order = "bysource"
autodoc_typehints = "description"  # in the parameter lists, where napoleon puts the units
autodoc_typehints_format = "short"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
# an "Attributes:" section as :ivar: fields of the class: autodoc documents each dataclass
# field itself (undoc-members), and two attribute directives for one name would collide
napoleon_use_ivar = True

# -- intersphinx -----------------------------------------------------------------------------
# The build must be offline and the same on every run with -W (CI has no internet beyond the
# package registry, and a network fetch is neither). So the inventories of Python, NumPy,
# SciPy, MuJoCo and Gymnasium are fetched only when WMR_DOCS_ONLINE=1 is set (a build with
# the links to their docs); by default intersphinx has no inventory and the references to
# those projects' names are ignored by nitpick_ignore_regex below, by package name only.
INTERSPHINX = {
    "python": ("https://docs.python.org/3", None),
    "numpy": ("https://numpy.org/doc/stable", None),
    "scipy": ("https://docs.scipy.org/doc/scipy", None),
    "mujoco": ("https://mujoco.readthedocs.io/en/stable", None),
    "gymnasium": ("https://gymnasium.farama.org", None),
}
ONLINE = os.environ.get("WMR_DOCS_ONLINE") == "1"
intersphinx_mapping = INTERSPHINX if ONLINE else {}

# -- nitpicky: every cross-reference resolves ------------------------------------------------
nitpicky = True
_THIRD_PARTY = (
    r"(numpy|np|scipy|mujoco|gymnasium|dm_env|dm_control|dask|distributed|pyarrow|"
    r"pandas|matplotlib|osqp|PIL|mediapy|tqdm|imageio)"
)
nitpick_ignore_regex = (
    []
    if ONLINE
    else [
        # names of the projects above (and the other dependencies, which publish no inventory
        # we could use offline): unresolvable without their inventories, see intersphinx
        (r"py:.*", _THIRD_PARTY + r"(\..*)?"),
    ]
)
nitpick_ignore_regex += [
    # the standard library: Python's own inventory is fetched only online (see intersphinx)
    (
        r"py:.*",
        r"(pathlib|collections|typing|dataclasses|argparse|concurrent|enum|io|os|"
        r"subprocess|types|contextlib|abc|tomllib|json|threading|multiprocessing|signal|numbers|"
        r"importlib|operator)\..*",
    ),
    (
        r"py:(class|obj|exc|func|data)",
        r"(int|float|str|bool|bytes|tuple|list|dict|set|"
        r"frozenset|object|type|callable|None|Ellipsis|NotImplemented|complex|slice|range|"
        r"Exception|ValueError|TypeError|KeyError|RuntimeError|OSError|SystemExit|"
        r"KeyboardInterrupt|ImportError|FileNotFoundError|StopIteration|Path|Callable|Iterable|"
        r"Iterator|Sequence|Mapping|Any|ClassVar|Protocol|NamedTuple)",
    ),
]

# -- sphinx-gallery --------------------------------------------------------------------------
# The examples are plug-ins (a controller, an observer: importing them runs nothing) and one
# script, identification/identify_mass.py, that simulates for minutes; none is executed at
# build time (only files named plot_*.py would be: there are none), so the build stays a
# matter of seconds and needs no GL. Their outputs are in the pages they cite.
sphinx_gallery_conf = {
    "examples_dirs": [str(HERE.parent / "examples")],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "plot_gallery": "False",
    "download_all_examples": False,
    "within_subsection_order": "FileNameSortKey",
    "copyfile_regex": r".*\.toml$",  # the scenario each plug-in is named by, downloadable too
}
