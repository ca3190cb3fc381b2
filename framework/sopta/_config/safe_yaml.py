"""Safe YAML loading that remembers where every key came from (file and line).

What a config may ask of the loader is bounded, so that a hostile or broken file is a clear
refusal instead of a hang or an exhausted memory: a config file is a regular file of at most
:data:`MAX_BYTES` (never a device or a FIFO, which would block or never end), nests at most
:data:`MAX_DEPTH` levels, and expands, with its aliases (``*name``) followed, to at most
:data:`MAX_NODES` values (700 bytes of nested aliases -- "billion laughs" -- expand to
billions).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

from .._base.errors import ConfigError

__all__ = ["Location", "SourceMap", "load_yaml_file", "parse_yaml_text", "read_bounded_text"]

#: the largest config (or map) file read, in bytes
MAX_BYTES = 4 * 1024 * 1024
#: how deep mappings and lists may nest (aliases followed)
MAX_DEPTH = 64
#: how many values (scalars, mappings, lists) a document may expand to, aliases followed
MAX_NODES = 200_000

Path_ = tuple[str | int, ...]
#: "file:line" of each key path
Location = str
SourceMap = dict[Path_, Location]


def parse_yaml_text(text: str, origin: str) -> tuple[Any, SourceMap]:
    """Parse YAML safely; return the data and the location of every key.

    Duplicate keys are refused (PyYAML would silently keep the last one), and so is a text
    that nests deeper than :data:`MAX_DEPTH` or expands to more than :data:`MAX_NODES` values.
    """
    try:
        _check_nesting(text, origin)  # before composing: the composer recurses per level
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        if node is not None:
            _check_expansion(node, origin)
        data = yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = exc.problem or exc.context or "invalid YAML"
        raise ConfigError(f"{origin}{line}: YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{origin}: YAML error: {exc}") from None
    except RecursionError:  # unreachable past the bounds above; kept as a clear refusal
        raise ConfigError(f"{origin}: YAML nests too deeply") from None
    sources: SourceMap = {}
    if node is not None:
        sources[()] = f"{origin}:{node.start_mark.line + 1}"
        _walk(node, (), origin, sources)
    return data, sources


_OPEN = (
    yaml.BlockMappingStartToken,
    yaml.BlockSequenceStartToken,
    yaml.FlowMappingStartToken,
    yaml.FlowSequenceStartToken,
)
_CLOSE = (yaml.BlockEndToken, yaml.FlowMappingEndToken, yaml.FlowSequenceEndToken)


def _check_nesting(text: str, origin: str) -> None:
    """Refuse a text whose mappings and lists nest deeper than MAX_DEPTH, at the line where
    it does (the scanner does not recurse, so this is safe for any depth)."""
    depth = 0
    for token in yaml.scan(text, Loader=yaml.SafeLoader):
        if isinstance(token, _OPEN):
            depth += 1
            if depth > MAX_DEPTH:
                raise ConfigError(
                    f"{origin}:{token.start_mark.line + 1}: YAML nests deeper than {MAX_DEPTH} "
                    "levels (no sopta config does)"
                )
        elif isinstance(token, _CLOSE):
            depth -= 1


def _check_expansion(root: yaml.Node, origin: str) -> None:
    """Refuse a document that, with its aliases followed, holds more than MAX_NODES values
    or nests deeper than MAX_DEPTH. Each distinct node is sized once (aliases share nodes),
    without recursion, so the check itself costs only the size of the text."""
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    active: set[int] = set()
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        children = _children(node)
        if not children_done:
            if key in size:
                continue
            if key in active:
                raise ConfigError(
                    f"{origin}:{node.start_mark.line + 1}: YAML alias refers to itself"
                )
            active.add(key)
            stack.append((node, True))
            stack.extend((child, False) for child in children if id(child) not in size)
            continue
        active.discard(key)
        size[key] = 1 + sum(size[id(child)] for child in children)
        depth[key] = 1 + max((depth[id(child)] for child in children), default=0)
        if size[key] > MAX_NODES or depth[key] > MAX_DEPTH:
            what = (
                f"expands to more than {MAX_NODES} values"
                if size[key] > MAX_NODES
                else f"nests deeper than {MAX_DEPTH} levels"
            )
            raise ConfigError(
                f"{origin}:{node.start_mark.line + 1}: YAML {what} with its aliases (*name) "
                "followed; no sopta config needs that many"
            )


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [item for pair in node.value for item in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _walk(node: yaml.Node, path: Path_, origin: str, sources: SourceMap) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: dict[str, int] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            line = key_node.start_mark.line + 1
            if key in seen:
                raise ConfigError(
                    f"{origin}:{line}: duplicate key {key!r} (first at line {seen[key]})"
                )
            seen[key] = line
            sources[(*path, key)] = f"{origin}:{line}"
            _walk(value_node, (*path, key), origin, sources)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            sources[(*path, index)] = f"{origin}:{item.start_mark.line + 1}"
            _walk(item, (*path, index), origin, sources)


def load_yaml_file(path: Path) -> tuple[Any, SourceMap]:
    """Read and parse a YAML file; a missing or unreadable file, one that is not a regular
    file (a device, a FIFO) or one larger than MAX_BYTES is a ConfigError."""
    return parse_yaml_text(read_bounded_text(path, "config file"), str(path))


def read_bounded_text(path: Path, what: str) -> str:
    """The UTF-8 text of a regular file of at most MAX_BYTES (checked before it is opened,
    so a FIFO never blocks and /dev/zero is never read)."""
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"{path}: not a regular file (a {what} must be one)")
        with open(path, "rb") as handle:
            data = handle.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {what}") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    if len(data) > MAX_BYTES:
        raise ConfigError(f"{path}: larger than {MAX_BYTES} bytes (a {what} is a small text)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: cannot read {what}: not UTF-8 text ({exc})") from None
