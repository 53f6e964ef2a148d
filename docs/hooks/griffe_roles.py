"""Griffe extension: the package's docstrings use reStructuredText roles
(``:func:`~memmae.telemetry.read_telemetry```, ``:data:`OPTIONS```) and
double-backtick literals, which read well in ``help()``; for the site they
become Markdown inline code (a ``~`` keeps the last component only)."""

from __future__ import annotations

import re
from typing import Any

from griffe import Extension, Object

ROLE = re.compile(r":(?:func|class|meth|data|attr|mod|exc|obj):`(~?)([^`]+)`")
LITERAL = re.compile(r"``([^`]+)``")


def _markdown(text: str) -> str:
    text = ROLE.sub(lambda m: f"`{m.group(2).split('.')[-1] if m.group(1) else m.group(2)}`", text)
    text = LITERAL.sub(lambda m: f"`{m.group(1)}`", text)
    # a reST literal block (``text::`` then an indented block) as a code block
    return re.sub(
        r"::\n\n((?:    .*\n|\n)+)", lambda m: ":\n\n```\n" + _dedent(m.group(1)) + "```\n\n", text
    )


def _dedent(block: str) -> str:
    return "".join(line[4:] + "\n" if line.strip() else "\n" for line in block.splitlines())


class ReSTRoles(Extension):
    """Rewrites every docstring once the package is loaded."""

    def on_package(self, *, pkg: Object, **kwargs: Any) -> None:
        def walk(obj: Object) -> None:
            if obj.docstring is not None:
                obj.docstring.value = _markdown(obj.docstring.value + "\n")
            for member in obj.members.values():
                if not member.is_alias:
                    walk(member)  # type: ignore[arg-type]

        walk(pkg)
