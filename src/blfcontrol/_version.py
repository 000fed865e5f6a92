"""The installed package's version (a module of its own, so that any module can import it
without importing the whole package)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("blfcontrol")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"
