"""Reading a YAML document from a file or text, with one-line errors that name the file."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from forestnav.core.errors import ScenarioError

_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

# YAML 1.2's float: `1e7` and `1.0e7` are numbers (PyYAML follows YAML 1.1, which wants `1.0e+7`).
_FLOAT_12 = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)


class _YamlLoader(_BaseLoader):  # type: ignore[misc,valid-type]
    """Safe loading with YAML 1.2 floats, and a duplicate key refused (the last one would silently win)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, yaml.Node] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:  # an unhashable key: the base constructor says so with its own mark
                continue
            if first is not None:
                raise yaml.constructor.ConstructorError(
                    None,
                    None,
                    f"duplicate key {key!r} (first at line {first.start_mark.line + 1})",
                    key_node.start_mark,
                )
            seen[key] = key_node
        return super().construct_mapping(node, deep=deep)


_YamlLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))
_YamlDumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def read_text(path: str | Path) -> str:
    """The file's text; refuses what is not a regular file (a FIFO or a device would never end)."""
    source = str(path)
    p = Path(path)
    if not p.exists():
        raise ScenarioError(source, "", "file not found")
    if not p.is_file():
        raise ScenarioError(source, "", "not a file")
    try:
        return p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(source, "", f"cannot read the file ({err.__class__.__name__})") from None


def parse_yaml(text: str, source: str) -> Any:
    """Any YAML value (YAML 1.2 numbers, no duplicate keys); a syntax error names the line and column."""
    try:
        return yaml.load(text, Loader=_YamlLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or "syntax error"
        raise ScenarioError(source, "", f"not valid YAML{where}: {problem}") from None
    except (ValueError, OverflowError, RecursionError) as err:  # a 5000-digit integer, a 13th month, deep nesting
        raise ScenarioError(source, "", f"a value cannot be read: {str(err).split(';')[0]}") from None


def parse_mapping(text: str, source: str, kind: str, needs: str) -> Mapping[str, Any]:
    """The YAML text as a mapping; `kind` names the document and `needs` what an empty one lacks."""
    data = parse_yaml(text, source)
    if data is None:
        raise ScenarioError(source, "", f"the file is empty; a {kind} needs {needs}")
    if not isinstance(data, Mapping):
        raise ScenarioError(source, "", f"a {kind} must be a YAML mapping of keys, not a {type(data).__name__}")
    return data


def load_mapping(path: str | Path, kind: str, needs: str) -> Mapping[str, Any]:
    return parse_mapping(read_text(path), str(path), kind, needs)


def resolve(ref: str, source: str) -> Path:
    """A path written in a document, relative to that document's folder (absolute paths as they are)."""
    p = Path(ref).expanduser()
    if p.is_absolute() or source.startswith("<"):
        return p
    return Path(source).resolve().parent / p


def dump_yaml(data: Mapping[str, Any]) -> str:
    # libyaml's emitter writes the same text as safe_dump, four times faster (a record's setup is written in a run)
    return yaml.dump(dict(data), Dumper=_YamlDumper, sort_keys=False, default_flow_style=None, width=110)
