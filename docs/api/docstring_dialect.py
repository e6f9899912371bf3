"""Griffe extension of the API reference: nbvtai's docstrings as Google-style Markdown.

nbvtai's docstrings are Google style with two habits of Sphinx that griffe's Google reader does not know:

- Arguments that go together share one item: ``width, height: depth image size in pixels.`` Griffe would take
  ``width, height`` for one name, warn that the signature has no such parameter, and render one row without a
  type. Such an item becomes one item per name, each with the whole description, so that every argument gets
  its own row and its type from the signature; a name that is not in the signature is still reported.
- Cross-references are Sphinx roles, ``:class:`SceneBank``` or ``:mod:`~nbvtai.data.params```, which Markdown
  would print with their role. They become code spans of the name (the last component after ``~``, as Sphinx
  shows it).

Each docstring is rewritten as it is loaded, before griffe parses it.
"""

from __future__ import annotations

import re
from typing import Any

from griffe import Extension, Object

_SECTION = re.compile(r"^(?P<indent>\s*)(?:Args|Arguments|Parameters|Other Parameters|Keyword Args):\s*$")
_NAME = r"\**[A-Za-z_][A-Za-z0-9_]*"
_GROUPED_ITEM = re.compile(
    r"^(?P<indent>\s+)(?P<names>" + _NAME + r"(?:\s*,\s*" + _NAME + r")+)\s*:(?P<description>\s.*|)$"
)
_ROLE = re.compile(r":(?:py:)?(?:mod|class|func|meth|data|attr|exc|obj|const):`(?P<short>~)?(?P<target>[^`]+)`")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def split_grouped_arguments(text: str) -> str:
    """``text`` with every argument item ``a, b: description`` of its argument sections rewritten as the
    items ``a: description`` and ``b: description`` (continuation lines repeated under each)."""
    lines = text.split("\n")
    result: list[str] = []
    section_indent: int | None = None  # indentation of the open argument section's header
    index = 0
    while index < len(lines):
        line = lines[index]
        index += 1
        header = _SECTION.match(line)
        if header:
            section_indent = len(header.group("indent"))
            result.append(line)
            continue
        if section_indent is not None and line.strip() and _indent(line) <= section_indent:
            section_indent = None  # text at the header's level ends the section
        item = _GROUPED_ITEM.match(line) if section_indent is not None else None
        if item is None:
            result.append(line)
            continue
        continuation = []
        while index < len(lines) and lines[index].strip() and _indent(lines[index]) > len(item.group("indent")):
            continuation.append(lines[index])
            index += 1
        for name in item.group("names").split(","):
            result.append(f"{item.group('indent')}{name.strip()}:{item.group('description')}")
            result.extend(continuation)
    return "\n".join(result)


def roles_as_code(text: str) -> str:
    """``text`` with every Sphinx cross-reference role replaced by a code span of its name."""

    def code(match: re.Match[str]) -> str:
        target = match.group("target")
        return f"`{target.rsplit('.', 1)[-1] if match.group('short') else target}`"

    return _ROLE.sub(code, text)


class DocstringDialect(Extension):
    """Rewrites every docstring as it is loaded (see the module docstring)."""

    def on_instance(self, *, obj: Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = roles_as_code(split_grouped_arguments(obj.docstring.value))
