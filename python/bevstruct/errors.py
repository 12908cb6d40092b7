"""Errors of the Python layer that are not input errors."""
from __future__ import annotations


class MissingDependency(ImportError):
    """An optional package a feature needs is not installed; the message names
    the package and the extra that brings it (``bevstruct run`` exits 3)."""
