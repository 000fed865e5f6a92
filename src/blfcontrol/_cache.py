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

__all__ = ["refresh"]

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


refresh()  # on import, before any compiled kernel is loaded
