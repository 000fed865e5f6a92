"""The files that ship with the package: where they are and their names. A leaf module (it imports
nothing of the package), so that ``blfcontrol scenarios`` and ``blfcontrol sweeps`` list them in a
fraction of a second, and the modules that read the files share one definition."""

from __future__ import annotations

from pathlib import Path

__all__ = ["BUNDLED_DIR", "BUNDLED_SWEEPS", "bundled_names"]

#: The folder of the bundled scenario files.
BUNDLED_DIR = Path(__file__).parent / "scenarios"
#: The folder of the bundled sweep files.
BUNDLED_SWEEPS = Path(__file__).parent / "sweeps"


def bundled_names(folder: Path = BUNDLED_DIR) -> list[str]:
    """The names (file stems, sorted) of the ``.toml`` files in ``folder``: by default the bundled
    scenarios. A name is its file's stem, which is what ``blfcontrol run NAME`` resolves, so the
    files are not read."""
    return sorted(p.stem for p in folder.glob("*.toml"))
