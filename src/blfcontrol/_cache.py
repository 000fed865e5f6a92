"""Keep Numba's on-disk cache of the compiled kernels consistent with the package's sources.

Numba's cache (``cache=True``) checks only the source file of the function it caches. The
compiled loops here are built from kernels in other modules (a barrier's gain is compiled into
the sampled loop of :mod:`blfcontrol.fast.sampled`), so after an edit of ``barriers.py`` alone
the cached loop would still run the old gain. At import, :func:`refresh` therefore hashes all of
the package's sources and, when the hash differs from the one the cache was built with, removes
the package's cache files (Numba then compiles afresh, once). Written by hand: Numba offers no
public hook for a cache that depends on several files.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["refresh", "tolerate_cache_write_errors"]

PACKAGE = Path(__file__).resolve().parent
STAMP = "blfcontrol-sources.sha256"


def sources_digest() -> str:
    """SHA-256 of every Python source of the package (paths and contents)."""
    h = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*.py")):
        h.update(str(path.relative_to(PACKAGE)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def cache_dirs() -> list[Path]:
    """Where Numba keeps the package's cache files: ``__pycache__`` beside each module, or the
    mirror of the package's folders under ``NUMBA_CACHE_DIR``."""
    dirs = {p.parent / "__pycache__" for p in PACKAGE.rglob("*.py")}
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root:
        for d in {p.parent for p in PACKAGE.rglob("*.py")}:
            sub = os.path.splitdrive(str(d))[1].lstrip(os.sep)
            dirs.add(Path(root) / sub)
    return sorted(dirs)


def refresh() -> None:
    """Remove the package's Numba cache files if they were built from other sources."""
    try:
        digest = sources_digest()
        stamp = PACKAGE / "__pycache__" / STAMP
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return
        for d in cache_dirs():
            if d.is_dir():
                for f in d.iterdir():
                    if f.suffix in (".nbi", ".nbc"):
                        f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:  # a read-only installation: Numba then caches elsewhere, or not at all
        return


def tolerate_cache_write_errors() -> None:
    """Make a failed write of this package's Numba cache (disk full, a file-size limit, a
    read-only folder) a warning instead of an error: the compiled code is in memory and runs; only
    the next process compiles again. Numba raises such an ``OSError`` from the call that compiled
    (ending the run) and has no option to tolerate it, hence this wrapper, which leaves every other
    package's cache as Numba made it."""
    import warnings

    from numba.core import caching

    original = caching.Cache.save_overload
    if getattr(original, "_blfcontrol", False):
        return

    def save_overload(self, sig, data):  # noqa: ANN001, ANN202
        try:
            return original(self, sig, data)
        except OSError as exc:
            py_file = getattr(getattr(self, "_py_func", None), "__code__", None)
            if py_file is None or not Path(py_file.co_filename).resolve().is_relative_to(PACKAGE):
                raise
            warnings.warn(f"the compiled code could not be cached ({exc.strerror or exc}); it runs, and the "
                          "next run compiles it again", RuntimeWarning, stacklevel=2)
            return None

    save_overload._blfcontrol = True  # type: ignore[attr-defined]
    caching.Cache.save_overload = save_overload


refresh()  # on import of the package, before any compiled kernel is loaded
# tolerate_cache_write_errors() needs Numba (0.35 s to import); :mod:`blfcontrol._numba`, which
# every module with compiled code imports, calls it, so that a command that compiles nothing
# (``--help``, ``scenarios``) does not import Numba.
