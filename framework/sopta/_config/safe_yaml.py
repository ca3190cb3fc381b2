"""Safe YAML loading that remembers where every key came from (file and line)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .._base.errors import ConfigError

__all__ = ["Location", "SourceMap", "load_yaml_file", "parse_yaml_text"]

Path_ = tuple[str | int, ...]
#: "file:line" of each key path
Location = str
SourceMap = dict[Path_, Location]


def parse_yaml_text(text: str, origin: str) -> tuple[Any, SourceMap]:
    """Parse YAML safely; return the data and the location of every key.

    Duplicate keys are refused (PyYAML would silently keep the last one).
    """
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = exc.problem or exc.context or "invalid YAML"
        raise ConfigError(f"{origin}{line}: YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{origin}: YAML error: {exc}") from None
    sources: SourceMap = {}
    if node is not None:
        sources[()] = f"{origin}:{node.start_mark.line + 1}"
        _walk(node, (), origin, sources)
    return data, sources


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
    """Read and parse a YAML file; a missing or unreadable file is a ConfigError."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read config file: {exc}") from None
    return parse_yaml_text(text, str(path))
