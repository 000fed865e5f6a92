"""A griffe extension for the reference pages: the docstrings' Sphinx roles as links.

The docstrings cross-reference with Sphinx roles (``:func:`~blfcontrol.barriers.gain_kernel```),
which read well in ``help()`` and in an editor; mkdocstrings renders Markdown, where such a role
shows as its raw text. This extension rewrites each role, once the package is loaded, into the
cross-reference of mkdocs-autorefs (``[`gain_kernel`][blfcontrol.barriers.gain_kernel]``) when the
target is on a reference page, and into inline code when it is not (a private helper, a module the
reference leaves out, another library's object), so that ``mkdocs build --strict`` fails on no
role and every link it makes resolves. A target is looked up as Sphinx would: as written, then
within the object's class, module and package. No library does this (mkdocstrings reads Google,
NumPy and Sphinx *sections*, not inline roles), hence this file.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|data|attr|exc|obj):`(~?)([^`<]+?)(?:\s*<([^>`]+)>)?`")
REFERENCE = Path(__file__).parent / "reference"


def rendered_modules() -> set[str]:
    """The modules the reference pages render (their ``::: module`` lines)."""
    out = set()
    for page in REFERENCE.glob("*.md"):
        out.update(m.group(1) for m in re.finditer(r"^:::\s*([\w.]+)", page.read_text(), re.M))
    return out


class SphinxRoles(griffe.Extension):
    """Rewrites the roles of every docstring of the package once it is loaded."""

    def __init__(self) -> None:
        super().__init__()
        self.modules = rendered_modules()

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:  # noqa: ARG002
        for obj in _walk(pkg):
            if obj.docstring is not None:
                obj.docstring.value = ROLE.sub(lambda m, o=obj: self._rewrite(m, o, pkg), obj.docstring.value)

    def _rewrite(self, m: re.Match[str], obj: griffe.Object, pkg: griffe.Module) -> str:
        tilde, text, explicit = m.group(1), m.group(2).strip(), m.group(3)
        target = (explicit or text).strip().removesuffix("()")
        shown = (text if explicit else (target.rsplit(".", 1)[-1] if tilde else target)) + ("()" if text.endswith("()") else "")
        path = self._resolve(target, obj, pkg)
        return f"[`{shown}`][{path}]" if path else f"`{shown}`"

    def _resolve(self, target: str, obj: griffe.Object, pkg: griffe.Module) -> str | None:
        scopes = [obj] + [p for p in _parents(obj)]
        for candidate in [target] + [f"{s.path}.{target}" for s in scopes]:
            found = _lookup(pkg, candidate)
            if found is not None and self._on_a_page(found):
                return found.path
        return None

    def _on_a_page(self, obj: griffe.Object | griffe.Alias) -> bool:
        if any(p.startswith("_") for p in obj.path.split(".")):
            return False  # private: the reference filters leave it out
        module = obj if obj.is_module else obj.module
        return module.path in self.modules  # a page renders the module and its public members


def _walk(obj: griffe.Object) -> Any:
    yield obj
    for member in obj.members.values():
        if not member.is_alias and member.parent is obj:
            yield from _walk(member)


def _parents(obj: griffe.Object) -> Any:
    p = obj.parent
    while p is not None:
        yield p
        p = p.parent


def _lookup(pkg: griffe.Module, path: str) -> griffe.Object | None:
    if path != pkg.path and not path.startswith(pkg.path + "."):
        return None
    node: Any = pkg
    for part in path.split(".")[1:]:
        try:
            node = node.members[part]
        except (KeyError, AttributeError):
            return None
        if node.is_alias:
            try:
                node = node.final_target
            except (griffe.AliasResolutionError, griffe.CyclicAliasError):
                return None
    return node
