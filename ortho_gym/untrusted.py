"""Reading files a user wrote: a bounded YAML loader and bounded quotes in error messages.

A suite or hyperparameter file is read by :func:`read_yaml` / :func:`load_yaml`, PyYAML's
safe loader with four more refusals, each a :class:`YamlInputError` naming the line:

* a file over :data:`MAX_YAML_BYTES` bytes, or not UTF-8 (the byte offset named);
* nesting deeper than :data:`MAX_DEPTH` (checked while composing, before Python's own
  recursion limit is near);
* more than :data:`MAX_NODES` nodes *once every alias is expanded* (an alias counts as a copy
  of its anchor: ``&a [x × 10]``, ``&b [*a × 10]``, … is 10ᵏ nodes after k levels although
  the file is a few hundred bytes), and an alias that refers to its own anchor (a cycle);
* a key repeated in one mapping (both lines named; YAML's last-wins would silently drop the
  first). Merge keys (``<<: *anchor``) and keys overriding a merged entry are not repeats.

:func:`short_repr` quotes a value in a message with a length bound (reprlib), and
:func:`clip` bounds a whole message, so no refusal prints a whole (possibly huge) value.
"""

from __future__ import annotations

import reprlib
from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

#: Largest YAML file read (bytes): a suite or hyperparameter file is a few kB.
MAX_YAML_BYTES = 1_000_000
#: Deepest nesting of collections accepted.
MAX_DEPTH = 50
#: Most nodes accepted once every alias is expanded.
MAX_NODES = 100_000
#: Longest quote of a value in a message (characters).
QUOTE_LIMIT = 200
#: Longest message (characters).
MESSAGE_LIMIT = 1500

_MERGE_TAG = "tag:yaml.org,2002:merge"


class YamlInputError(ValueError):
    """A YAML text that is refused (too big, too deep, an alias bomb, a repeated key)."""


# ---------------------------------------------------------------------------- quoting
def _quoter() -> reprlib.Repr:
    quoter = reprlib.Repr()
    quoter.maxlevel = 3
    quoter.maxlist = quoter.maxtuple = quoter.maxset = quoter.maxdict = 8
    quoter.maxstring = 120
    quoter.maxother = 80
    return quoter


_QUOTER = _quoter()


def short_repr(value: object, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` abridged: at most 8 items per collection, 3 levels, ``limit`` chars.

    Costs O(limit) whatever the size of ``value`` (reprlib stops at the bounds).
    """
    return clip(_QUOTER.repr(value), limit)


def clip(text: str, limit: int = MESSAGE_LIMIT) -> str:
    """``text``, or its first characters and how many were left out when over ``limit``."""
    if len(text) <= limit:
        return text
    kept = max(limit - 40, 0)
    return f"{text[:kept]}… ({len(text) - kept} more characters)"


# ---------------------------------------------------------------------------- loading
class _BoundedLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader with a depth bound and a refusal of repeated keys."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Node | None, index: object) -> Node:
        """Compose as PyYAML does, refusing nesting deeper than :data:`MAX_DEPTH`."""
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise YamlInputError(
                    f"line {mark.line + 1}: collections nested deeper than {MAX_DEPTH} levels"
                )
            return super().compose_node(parent, index)  # type: ignore[no-any-return]
        finally:
            self._depth -= 1

    def compose_mapping_node(self, anchor: str | None) -> MappingNode:
        """Compose a mapping, refusing a repeated key (before any merge key is applied)."""
        node = super().compose_mapping_node(anchor)
        _refuse_repeated_keys(self, node)
        return node  # type: ignore[no-any-return]


def _refuse_repeated_keys(loader: yaml.SafeLoader, node: MappingNode) -> None:
    """:class:`YamlInputError` naming the key and both lines when a scalar key repeats."""
    seen: dict[object, int] = {}
    for key_node, _ in node.value:
        if key_node.tag == _MERGE_TAG or not isinstance(key_node, ScalarNode):
            continue
        key = loader.construct_object(key_node)
        line = key_node.start_mark.line + 1
        try:
            first = seen.get(key)
        except TypeError:  # unhashable: PyYAML refuses it itself
            continue
        if first is not None:
            raise YamlInputError(
                f"duplicate key {short_repr(key)} at line {line} (first at line {first}); "
                "a key may appear once in a mapping"
            )
        seen[key] = line


def expanded_size(root: Node, limit: int = MAX_NODES) -> int:
    """Nodes of ``root`` with every alias expanded (stops counting past ``limit``).

    An alias is the same :class:`~yaml.nodes.Node` object as its anchor, so the size of a
    node is 1 + the sizes of its children, each shared node computed once (O(distinct
    nodes)). A node that is its own descendant (a recursive alias) raises
    :class:`YamlInputError`.
    """
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if id(node) in sizes:
            continue
        children = _children(node)
        if children_done:
            open_nodes.discard(id(node))
            sizes[id(node)] = min(1 + sum(sizes[id(c)] for c in children), limit + 1)
            continue
        if id(node) in open_nodes:
            continue
        open_nodes.add(id(node))
        stack.append((node, True))
        for child in children:
            if id(child) in open_nodes:
                raise YamlInputError(
                    f"line {child.start_mark.line + 1}: an alias refers to its own anchor "
                    "(a recursive structure)"
                )
            if id(child) not in sizes:
                stack.append((child, False))
    return sizes[id(root)]


def _children(node: Node) -> list[Node]:
    if isinstance(node, SequenceNode):
        return list(node.value)
    if isinstance(node, MappingNode):
        return [part for pair in node.value for part in pair]
    return []


def load_yaml(text: str) -> Any:
    """The data of the YAML document ``text``, within the bounds of the module docstring.

    Raises :class:`YamlInputError` for a bound or a repeated key, ``yaml.YAMLError`` for
    text that is not YAML.
    """
    loader = _BoundedLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        size = expanded_size(node)
        if size > MAX_NODES:
            raise YamlInputError(
                f"more than {MAX_NODES} values once its aliases are expanded (an alias counts "
                "as a copy of its anchor); refused"
            )
        return loader.construct_document(node)
    finally:
        loader.dispose()


def read_yaml(path: Path) -> Any:
    """:func:`load_yaml` of the file ``path`` (UTF-8, at most :data:`MAX_YAML_BYTES`).

    Raises ``OSError`` when it cannot be read, :class:`YamlInputError` when it is too big or
    not UTF-8 (naming the byte offset), and as :func:`load_yaml`.
    """
    with Path(path).open("rb") as stream:
        data = stream.read(MAX_YAML_BYTES + 1)
    if len(data) > MAX_YAML_BYTES:
        raise YamlInputError(f"larger than {MAX_YAML_BYTES} bytes; refused")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise YamlInputError(
            f"not UTF-8 text (byte {data[exc.start]:#04x} at offset {exc.start}); save it as UTF-8"
        ) from None
    return load_yaml(text)
