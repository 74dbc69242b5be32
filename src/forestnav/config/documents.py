"""Reading a YAML document from a file or text, with one-line errors that name the file."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from forestnav.core.errors import ScenarioError

_YamlLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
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


def parse_mapping(text: str, source: str, kind: str, needs: str) -> Mapping[str, Any]:
    """The YAML text as a mapping; `kind` names the document and `needs` what an empty one lacks."""
    try:
        data = yaml.load(text, Loader=_YamlLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or "syntax error"
        raise ScenarioError(source, "", f"not valid YAML{where}: {problem}") from None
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
