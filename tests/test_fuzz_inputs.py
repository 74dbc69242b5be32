"""Property: mutate a valid scenario or magnetometer CSV any way at all, and the CLI answers (exit 0 or 2),
never with a traceback, never hanging.

Scenarios are mutated as data (a key dropped, renamed or duplicated; a value replaced by one of any
type, from 400-digit integers to NaN) and as text (a line deleted, a character replaced). A scenario
that still loads is run, its duration capped so that a slow mutation shows up as a deadline miss
(hypothesis's `deadline`, 10 s) and not as a long test. CSVs are mutated cell by cell and line by line.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from forestnav.cli import main
from forestnav.core.errors import ForestnavError
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import parse_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted(p for p in (ROOT / "scenarios").rglob("*.yaml") if "machine:" not in p.read_text())
RUN_CAP_S = 30.0  # simulated seconds a mutated scenario may run for

SETTINGS: dict[str, Any] = dict(
    deadline=10_000,  # ms: an example slower than this is a hang for a user
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,  # CI sees the same examples every time
)

FACTORS = [-1.0, 0.0, 0.5, 2.0, 10.0, 1e3, 1e6, -1e-3]

values = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.integers(min_value=-(10**400), max_value=10**400),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([0, -1, 1e7, 1e300, -1e-300, 552000, 4450000]),
        st.text(max_size=12),
    ),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=8,
)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.extend(_paths(v, (*prefix, i)))
    return out


def _set(node: Any, path: tuple[Any, ...], value: Any, how: str) -> None:
    parent = node
    for k in path[:-1]:
        parent = parent[k]
    last = path[-1]
    if how == "perturb":  # a plausible typo: a number scaled, negated or zeroed; anything else left alone
        old = parent[last]
        if isinstance(old, int | float) and not isinstance(old, bool):
            parent[last] = old * value
    elif how == "replace":
        parent[last] = value
    elif how == "delete":
        del parent[last]
    elif how == "rename" and isinstance(parent, dict):
        parent[str(value)[:10] or "x"] = parent.pop(last)


@st.composite
def mutated_scenarios(draw: st.DrawFn) -> str:
    path = draw(st.sampled_from(SCENARIOS))
    text = path.read_text()
    data = yaml.safe_load(text)
    for _ in range(draw(st.integers(1, 2))):
        paths = _paths(data)
        if not paths:
            break
        where = draw(st.sampled_from(paths))
        how = draw(st.sampled_from(["perturb"] * 4 + ["replace", "delete", "rename"]))
        value = draw(st.sampled_from(FACTORS)) if how == "perturb" else draw(values)
        _set(data, where, value, how)
    out = yaml.safe_dump(data, sort_keys=False)
    if draw(st.integers(0, 3)) == 0:  # text-level damage: a line gone, a character swapped, a key repeated
        lines = out.splitlines()
        i = draw(st.integers(0, max(0, len(lines) - 1)))
        kind = draw(st.sampled_from(["drop", "char", "repeat"]))
        if lines and kind == "drop":
            del lines[i]
        elif lines and kind == "char":
            j = draw(st.integers(0, max(0, len(lines[i]) - 1)))
            lines[i] = lines[i][:j] + draw(st.sampled_from(list(":[]{}-#'\"&*!|> \t0e."))) + lines[i][j + 1 :]
        elif lines:
            lines.append(lines[i])
        out = "\n".join(lines) + "\n"
    return out


@pytest.mark.timeout(600)
@settings(max_examples=150, **SETTINGS)
@given(text=mutated_scenarios())
def test_a_mutated_scenario_loads_or_is_refused_in_one_line(tmp_path: Path, text: str) -> None:
    try:
        scenario = parse_scenario(text, "fuzz.yaml")
    except ForestnavError as err:
        event("refused")
        assert "\n" not in str(err) and str(err).startswith("fuzz.yaml")
        return
    event("ran")
    capped = scenario.with_world(duration_limit_s=min(scenario.world.duration_limit_s, RUN_CAP_S))
    try:
        result = simulate(capped)
    except ForestnavError as err:  # a run may refuse what only a run can find (a planner's bounds)
        assert "\n" not in str(err)
        return
    assert result.summary["sim_time_s"] <= RUN_CAP_S + 1.0


def _good_csv(rng: np.random.Generator, n: int = 60) -> list[list[str]]:
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    m = 45.0 * u @ np.diag([1.1, 0.9, 1.0]) + np.array([12.0, -7.0, 3.0])
    return [["mx", "my", "mz"], *([f"{v:.4f}" for v in row] for row in m)]


cells = st.one_of(
    st.sampled_from(["", "nan", "inf", "-inf", "1e201", "-1e308", "0", "abc", "1,2", '"', "9" * 400, "1e-320"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=6),
)


@st.composite
def mutated_csvs(draw: st.DrawFn) -> str:
    rows = _good_csv(np.random.default_rng(draw(st.integers(0, 3))), draw(st.integers(0, 80)))
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["cell", "cell", "drop_row", "drop_col", "header", "scale"]))
        if not rows:
            break
        r = draw(st.integers(0, len(rows) - 1))
        if kind == "cell" and rows[r]:
            rows[r][draw(st.integers(0, len(rows[r]) - 1))] = draw(cells)
        elif kind == "drop_row":
            del rows[r]
        elif kind == "drop_col" and rows[r]:
            del rows[r][draw(st.integers(0, len(rows[r]) - 1))]
        elif kind == "header":
            rows[0] = [draw(st.sampled_from(["MX", "mx ", "m x", "ax", "t", "mz", ""])) for _ in rows[0]]
        elif kind == "scale":  # the same field in nT, or in gauss
            k = draw(st.sampled_from([1000.0, 1e-2, 1e200]))
            rows[1:] = [[_scaled(c, k) for c in row] for row in rows[1:]]
    return "\n".join(",".join(row) for row in rows) + "\n"


def _scaled(cell: str, k: float) -> str:
    try:
        v = float(cell)
    except ValueError:
        return cell
    return repr(v * k) if math.isfinite(v * k) else cell


@pytest.mark.timeout(600)
@settings(max_examples=150, **SETTINGS)
@given(text=mutated_csvs())
def test_a_mutated_magnetometer_csv_is_fitted_or_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str
) -> None:
    path = tmp_path / "mag.csv"
    path.write_text(text)
    code = main(["calibrate-mag", str(path), "--json"])
    event(f"exit {code}")
    err = capsys.readouterr().err
    assert code in (0, 2), err
    if code == 2:
        assert len([line for line in err.splitlines() if line.startswith("forestnav: error")]) == 1, err


def test_the_mutations_start_from_scenarios_that_load() -> None:
    assert len(SCENARIOS) >= 5
    for p in SCENARIOS:
        parse_scenario(p.read_text(), str(p))
