"""The package's version, at the bottom of the layers: what a run records (``feedrig`` in
its versions) without importing the package's ``__init__`` (which imports the rig)."""

from __future__ import annotations

__all__ = ["__version__"]

__version__ = "0.1.0"
