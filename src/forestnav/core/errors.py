"""Typed errors. Each carries what a user needs to fix the input; the CLI prints str(err) on one line."""

from __future__ import annotations


class ForestnavError(Exception):
    """Base of every error forestnav raises on purpose."""


class ScenarioError(ForestnavError):
    """A scenario file is missing, not YAML, or does not match the schema."""

    def __init__(self, source: str, key_path: str, problem: str) -> None:
        self.source = source
        self.key_path = key_path
        self.problem = problem
        where = f"{source}: {key_path}: " if key_path else f"{source}: "
        super().__init__(where + problem)


class ConfigError(ForestnavError):
    """A configuration value is invalid (outside a scenario file)."""


class UnknownPluginError(ConfigError):
    """A controller/planner/estimator name that the registry does not know."""

    def __init__(self, kind: str, name: str, known: list[str]) -> None:
        self.kind = kind
        self.name = name
        self.known = sorted(known)
        super().__init__(f"unknown {kind} {name!r}; known: {', '.join(self.known)}")


class CalibrationError(ForestnavError):
    """Calibration input cannot give a trustworthy result."""


class NoPathError(ForestnavError):
    """A planner found no path between start and goal."""


class GoalInObstacleError(ForestnavError):
    """A goal lies inside an obstacle and cannot be moved to a free point."""


class DriverError(ForestnavError):
    """A device or stream could not be opened or read."""


class LinkError(ForestnavError):
    """The serial link to the microcontroller failed."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every command finishes its files the same way for both."""
