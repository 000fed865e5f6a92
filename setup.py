"""Build hook: a wheel of blfcontrol carries the compiled loops of the paper's runs and a URDF arm's.

Numba compiles the compiled loops on their first call and keeps them in its cache beside the
sources (``__pycache__``), keyed by the sources' contents, the Numba version and this machine's
CPU. Compiling them while the wheel is built (``pip install .`` builds it on the machine it
installs on) puts that cache in the wheel, so the first ``blfcontrol run paper`` after installing
loads it rather than compiling for tens of seconds, as a package of compiled extensions would;
the compiled loops are typed by the kinds of a run's parts, not the arm's size, so the UR5's
runs compiled here serve every URDF arm.
A cache that does not fit where the wheel lands (another CPU, another Numba) is not used: those
runs compile as they would without it.

``BLFCONTROL_BUILD_CACHE=0`` skips it; an editable install (``pip install -e .``) never does it
(its sources are the working tree, compiled on first use). A failure here is a warning only: the
package works without the cache. Everything else about the build is in ``pyproject.toml``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

#: What the build compiles: blfcontrol.compiling.DEFAULT_SCENARIOS (the paper's continuous and
#: sampled runs, the UR5's sampled run, their real-time controllers) and the UR5's continuous run.
_BUILD = "from blfcontrol.compiling import build_cache; build_cache()"


class BuildPyWithCache(build_py):
    """``build_py``, then the compile of the loops into the built package's cache."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False) or os.environ.get("BLFCONTROL_BUILD_CACHE", "1") == "0":
            return
        lib = Path(self.build_lib).resolve()
        env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
        # the build environment's own path entries (pip's isolated environment) stay after it
        env["PYTHONPATH"] = os.pathsep.join([str(lib), *filter(None, [os.environ.get("PYTHONPATH")])])
        env["PYTHONDONTWRITEBYTECODE"] = "1"  # the wheel gets the Numba cache only; pip writes the .pyc
        start = time.perf_counter()
        print("blfcontrol: compiling the paper's and the URDF arms' loops into the wheel's cache "
              "(a few minutes on 2 cores; BLFCONTROL_BUILD_CACHE=0 skips it)", flush=True)
        try:
            subprocess.run([sys.executable, "-c", _BUILD], env=env, cwd=lib, check=True, timeout=3600)
        except (OSError, subprocess.SubprocessError) as exc:
            self.warn(f"blfcontrol: the compiled loops were not built into the wheel ({exc}); "
                      "the first runs after installing compile them instead")
            return
        print(f"blfcontrol: compiled in {time.perf_counter() - start:.0f} s", flush=True)


setup(cmdclass={"build_py": BuildPyWithCache})
