"""Griffe extension for the API reference (mkdocs.yml): jaxboom's docstrings as mkdocstrings reads them.

Two rewrites, of the docstrings griffe reads for the site only (never of the package):

- Sphinx roles -> Markdown code. jaxboom's docstrings name other objects the Sphinx way
  (:class:`~jaxboom.Params`, :func:`simulate`, :meth:`State.from_throw`). mkdocstrings renders
  docstrings as Markdown, where those roles would show up verbatim, so each becomes a code span
  with the name as Sphinx would display it: ``~a.b.C`` -> ``C``, ``Title <target>`` ->
  ``Title``, anything else as written.
- ``Example:`` -> ``Examples:``. Both are Google-style section titles (napoleon reads both), but
  griffe parses only the plural as an examples section, with its ``>>>`` lines as code; the
  singular would render as an admonition whose ``>>>`` lines become nested block quotes.
"""

from __future__ import annotations

import re

import griffe

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|mod|data|exc|obj|const|ref):`([^`]+)`")


def _display(target: str) -> str:
    target = target.strip()
    m = re.fullmatch(r"(.*?)\s*<[^>]+>", target)
    if m:  # explicit title
        return m.group(1)
    if target.startswith("~"):
        return target[1:].rsplit(".", 1)[-1]
    return target


_EXAMPLE = re.compile(r"^(\s*)Example:[ \t]*$", flags=re.M)


def rewrite(text: str) -> str:
    """The docstring ``text`` with Sphinx roles as Markdown code spans and ``Example:`` as ``Examples:``."""
    text = _ROLE.sub(lambda m: f"`{_display(m.group(1))}`", text)
    return _EXAMPLE.sub(r"\1Examples:", text)


class RstRoles(griffe.Extension):
    """Apply :func:`rewrite` to every docstring griffe loads."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = rewrite(obj.docstring.value)
