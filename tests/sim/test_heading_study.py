"""Heading accuracy on the multipath over rough ground: what each stage of the compass pipeline buys."""

from __future__ import annotations

import math
from pathlib import Path

from forestnav.sim.heading_study import heading_study
from forestnav.sim.scenario import load_scenario
from forestnav.sim.world import TerrainConfig

MULTIPATH = Path(__file__).resolve().parents[2] / "scenarios" / "multipath.yaml"


def test_fused_heading_is_within_a_degree_where_the_raw_compass_is_tens_of_degrees_off() -> None:
    tilt = math.radians(4.0)
    sc = load_scenario(MULTIPATH).with_world(terrain=TerrainConfig(tilt, tilt))
    r = heading_study(sc, seed=1)
    assert r["completed"] is True and r["samples"] > 3000
    assert r["raw_rmse_deg"] > 15.0  # hard and soft iron uncorrected
    assert r["calibrated_tilt_rmse_deg"] < 0.6 * r["calibrated_level_rmse_deg"]  # tilt compensation matters here
    assert r["ekf_fused_rmse_deg"] <= 1.0
