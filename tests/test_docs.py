"""The documentation site (mkdocs.yml: the pages under docs/ and the reference generated from the
docstrings) builds in strict mode: a broken link, a missing page or a reference to an object that
does not exist fails the suite."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_docs_site_builds_in_strict_mode(tmp_path: Path) -> None:
    site = tmp_path / "site"
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file",
                          str(ROOT / "mkdocs.yml"), "--site-dir", str(site)],
                         capture_output=True, text=True, check=False, cwd=ROOT)  # mkdocs.yml names docs/sphinx_roles.py
    assert res.returncode == 0, res.stderr[-4000:]
    # the reference is the docstrings' text: the filter's equation and its label are on its page
    controllers = (site / "reference" / "controllers" / "index.html").read_text(encoding="utf-8")
    assert "filter_rate" in controllers and "Eq. (wdot)" in controllers
    # the docstrings' Sphinx roles became links (docs/sphinx_roles.py), none is left as raw text
    import re

    pages = {f: f.read_text(encoding="utf-8") for f in (site / "reference").rglob("*.html")}
    raw = {f.parent.name for f, html in pages.items() if re.search(r":(func|class|meth|mod|data|attr):`", html)}
    assert not raw, f"raw Sphinx roles on the reference pages {sorted(raw)}"
    assert 'href="../barriers/#blfcontrol.barriers.' in controllers  # a link across pages, to a barrier
    # every page of the nav was written, the tutorial among them
    assert (site / "tutorial" / "index.html").is_file() and (site / "index.html").is_file()


def test_the_readme_links_to_pages_that_exist() -> None:
    """The README (shown by the repository host, outside the site) links to docs/ pages by path."""
    import re

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", readme)
    local = [t for t in targets if "://" not in t]
    assert local, "the README links to no page"
    missing = [t for t in local if not (ROOT / t).exists()]
    assert not missing, missing
