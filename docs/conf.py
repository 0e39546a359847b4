"""Sphinx configuration of the sweepfield documentation site (MyST Markdown, Furo theme).

Build: ``sphinx-build -W -b html docs docs/_build/html`` (the ``docs`` extra). The tables that come from the
code are written first (``baselines.doctables``), so the site always shows the code's keywords, presets and
agents.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from baselines.doctables import write_all  # noqa: E402
from sweep_env import __version__  # noqa: E402

write_all(Path(__file__).parent / "generated")

project = "sweepfield"
author = "the sweepfield team"
release = version = __version__
copyright = "2026, the sweepfield team"
# sphinx-mathjax-offline bundles MathJax and points mathjax_path at the copy: equations render without a network.
extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx-mathjax-offline",
]
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build", "results/**", "generated/*.md", "verdict.md"]
html_theme = "furo"
html_title = f"sweepfield {version}"
html_static_path: list[str] = []
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": False}
nitpicky = False
suppress_warnings: list[str] = []
