"""Sphinx configuration of the API reference (extra mjdob[docs]).

Built in CI with warnings as errors::

    sphinx-build -W --keep-going -b html docs/api docs/api/_build
"""
project = "mjdob"
author = "mjdob contributors"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon"]
napoleon_numpy_docstring = True
napoleon_google_docstring = False
napoleon_use_rtype = False
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "undoc-members": False}
# third-party and forward-referenced names in signatures are not ours to resolve
nitpicky = False
html_theme = "alabaster"
exclude_patterns = ["_build"]
