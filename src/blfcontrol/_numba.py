"""Numba, with the package's rule for its cache in force: every module of the package that
defines compiled code imports this module first (``from . import _numba``), so that a failed write
of the cache is a warning (:func:`blfcontrol._cache.tolerate_cache_write_errors`) before anything
compiles, and a command that compiles nothing never imports Numba."""

from __future__ import annotations

from ._cache import tolerate_cache_write_errors

__all__: list[str] = []

tolerate_cache_write_errors()
