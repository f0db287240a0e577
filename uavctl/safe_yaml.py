"""Reading the user's YAML files (scenarios, sweeps) safely: PyYAML's SafeLoader with limits.

On top of `yaml.safe_load`, the loader
- resolves plain scalars as the YAML 1.2 core schema does, not as PyYAML's YAML 1.1: only true/false
  (True, TRUE, ...) are booleans (`yes`, `off` stay strings), integers are decimal, `0o17` octal or
  `0x1f` hexadecimal (`010` is ten, `1_000` and `1:30` are strings, not 1000 and 90), floats may
  lack the dot or the exponent's sign (`1e-3`, `1.0e12`), and dates stay strings;
- refuses a key given twice in one mapping (PyYAML silently keeps the last value);
- refuses nesting deeper than MAX_DEPTH (PyYAML's composer recurses, and 50,000 levels end in a
  RecursionError) and documents whose aliases expand to more than MAX_NODES nodes (a "billion laughs"
  file of under 1 kB expands to 10^9 nodes);
- refuses files over MAX_BYTES, and files that are not UTF-8 text.
Every refusal is an InputError naming the file, and where it can the line and the key path.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

MAX_BYTES = 1_000_000  # a scenario is a few kB; a sweep with a long list of cases, some tens of kB
MAX_DEPTH = 64  # the deepest scenario key path is about 6 levels
MAX_NODES = 200_000  # scalars, lists and mappings after expanding aliases

# The YAML 1.2 core schema's tag resolution (yaml.org/spec/1.2.2, 10.3.2), in place of PyYAML's YAML 1.1 rules
_CORE_SCHEMA = (
    ("tag:yaml.org,2002:null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
    ("tag:yaml.org,2002:bool", r"^(?:true|True|TRUE|false|False|FALSE)$", list("tTfF")),
    ("tag:yaml.org,2002:int", r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", list("-+0123456789")),
    ("tag:yaml.org,2002:float",
     r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$",
     list("-+0123456789.")),
    ("tag:yaml.org,2002:merge", r"^<<$", ["<"]),  # not core schema, but PyYAML's merge keys (`<<: *base`)
)


class InputError(ValueError):
    """A YAML file that cannot be read; the message names the file (and line, key path where known)."""


class _LimitedLoader(yaml.SafeLoader):
    """SafeLoader with the YAML 1.2 core schema, a duplicate-key check and depth and size limits."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._path: list[str] = []  # key path of the node being composed
        self._size: dict[int, int] = {}  # id(node) -> node count with aliases expanded
        self._keep: list[yaml.Node] = []  # keeps the nodes of _size alive, so ids are not reused

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        if parent is not None:
            self._path.append(f"[{index}]" if isinstance(index, int) else f".{getattr(index, 'value', '?')}")
        event = self.peek_event()
        if len(self._path) > MAX_DEPTH:
            raise _error(f"nested deeper than {MAX_DEPTH} levels", event.start_mark, self._path)
        anchored = self.anchors.get(event.anchor) if isinstance(event, yaml.AliasEvent) else None
        if anchored is not None and id(anchored) not in self._size:  # the anchor's node is not complete
            raise _error(f"alias *{event.anchor} refers to the node that contains it (a structure without "
                             "end); allowed: aliases to complete nodes", event.start_mark, self._path)
        node = super().compose_node(parent, index)
        self._count(node)
        if parent is not None:
            self._path.pop()
        return node

    def compose_mapping_node(self, anchor: str | None) -> yaml.MappingNode:
        node = super().compose_mapping_node(anchor)
        seen: dict[tuple[str, str], yaml.Node] = {}
        for key, _ in node.value:
            if not isinstance(key, yaml.ScalarNode) or key.tag == "tag:yaml.org,2002:merge":
                continue
            first = seen.setdefault((key.tag, key.value), key)
            if first is not key:
                raise _error(f"key '{key.value}' given twice (first on line {first.start_mark.line + 1}); "
                             "allowed: each key once", key.start_mark, [*self._path, f".{key.value}"])
        return node

    def _count(self, node: yaml.Node) -> None:
        """Record the node's expanded size (1 + its children's, an alias counting all it stands for)."""
        if id(node) in self._size:
            return  # an alias of a node already counted
        children = []
        if isinstance(node, yaml.SequenceNode):
            children = node.value
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        size = 1 + sum(self._size[id(c)] for c in children)
        if size > MAX_NODES:
            raise _error(f"expands to more than {MAX_NODES} values (aliases repeat what they refer to); "
                         "allowed: a smaller file", node.start_mark, self._path)
        self._size[id(node)] = size
        self._keep.append(node)


def _construct_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    """A core schema integer: decimal (with its sign), 0o octal or 0x hexadecimal; no 1.1 `0b`, `0` octal,
    `_` or sexagesimal forms (the resolver does not tag those as ints)."""
    text = loader.construct_scalar(node)
    try:
        if text.startswith(("0o", "0x")):
            return int(text[2:], 8 if text[1] == "o" else 16)
        return int(text, 10)
    except ValueError:  # an explicit `!!int` on something else
        raise yaml.constructor.ConstructorError(None, None, f"{text!r} is not a YAML 1.2 integer",
                                                node.start_mark) from None


_LimitedLoader.yaml_implicit_resolvers = {}  # replaces the YAML 1.1 rules inherited from SafeLoader
for _tag, _pattern, _first in _CORE_SCHEMA:
    _LimitedLoader.add_implicit_resolver(_tag, re.compile(_pattern), _first)
_LimitedLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def _error(problem: str, mark: yaml.Mark, path: list[str]) -> yaml.MarkedYAMLError:
    shown = path if len(path) <= 8 else [*path[:6], f"... ({len(path)} levels)"]
    where = "".join(shown).lstrip(".") or "(top level)"
    return yaml.MarkedYAMLError(problem=f"{where}: {problem}", problem_mark=mark)


def read_yaml(path: str | Path, what: str = "file") -> Any:
    """The content of a YAML file, or InputError naming the file (`what`: the scenario file, ...) and
    what is wrong with it."""
    p = Path(path)
    try:
        if p.is_dir():
            raise InputError(f"{p}: is a folder, not a YAML file")
        with open(p, "rb") as f:
            raw = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise InputError(f"{p}: cannot read the {what} ({exc.strerror})") from None
    if len(raw) > MAX_BYTES:
        raise InputError(f"{p}: larger than {MAX_BYTES // 1000} kB; allowed: a YAML file up to that size")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{p}: not a YAML text file (byte 0x{raw[exc.start]:02x} at offset {exc.start} "
                         "is not UTF-8)") from None
    return parse_yaml(text, str(p))


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text with the limits above; errors are InputError naming `source`."""
    try:
        return yaml.load(text, Loader=_LimitedLoader)  # a SafeLoader subclass: no arbitrary objects
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        line = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = exc.problem or str(exc)
        raise InputError(f"{source}: not valid YAML: {line}{problem}") from None
    except yaml.YAMLError as exc:  # a reader error (control characters, NUL bytes)
        raise InputError(f"{source}: not valid YAML: {exc}".replace("\n", " ")) from None
