"""A griffe extension for the API reference (mkdocs.yml): the docstrings' Sphinx roles as links.

The docstrings are numpydoc and write cross-references as Sphinx roles
(``:func:`simulate```, ``:class:`~fuzzyquad.params.Robot```). Markdown does not know them;
this turns each into a link to the object's entry in the reference, shown as code (the
last name only with ``~``, as Sphinx does). A name is resolved from the scope of the
docstring's object, as Sphinx resolves it; a link to an object the reference does not
render (a private helper, a compiled kernel) is shown as plain code. A literal block's
``::`` becomes ``:``.
"""

from __future__ import annotations

import html
import re

import griffe

ROLE = re.compile(r":(?:func|class|meth|data|mod|attr|exc|obj):`(~?)([^`]+)`")
LITERAL_BLOCK = re.compile(r"(\S)::$", flags=re.M)


def _target(obj: griffe.Object, name: str) -> str:
    """The full path of ``name`` seen from ``obj`` (``name`` itself if it cannot be resolved)."""
    name = name.strip().removesuffix("()")
    if name.startswith("fuzzyquad"):
        return name
    if name.startswith("."):  # relative to the docstring's package
        module = obj.module
        package = module if module.is_init_module else module.parent
        return f"{package.path}{name}"
    head, _, rest = name.partition(".")
    try:
        path = obj.resolve(head)
    except (griffe.NameResolutionError, griffe.AliasResolutionError, KeyError):
        return name
    return f"{path}.{rest}" if rest else path


def _rewrite(obj: griffe.Object, text: str) -> str:
    def link(match: re.Match) -> str:
        short, name = match.groups()
        target = _target(obj, name)
        shown = name.strip().rpartition(".")[2] if short else name.strip()
        return (
            f'<autoref identifier="{html.escape(target)}" optional>'
            f"<code>{html.escape(shown)}</code></autoref>"
        )

    return LITERAL_BLOCK.sub(r"\1:", ROLE.sub(link, text))


class SphinxRoles(griffe.Extension):
    def on_package(self, *, pkg: griffe.Module, **kwargs) -> None:
        stack: list[griffe.Object] = [pkg]
        while stack:
            obj = stack.pop()
            if obj.docstring is not None:
                obj.docstring.value = _rewrite(obj, obj.docstring.value)
            stack.extend(m for m in obj.members.values() if not m.is_alias)
