"""`forestnav drive` against `forestnav sim-machine`: the real drivers, link and loop, no hardware.

All pairs run at once (tests/runtime/hil.py) and each test reads its own pair's summaries: drive's
(goals, stops with the input ages at each stop, link and driver counters) and sim-machine's
(scored against the simulated truth, with the microcontroller's watchdog events).
Timing figures (tick p99, jitter) are measured and reported by the runs but not asserted here:
this machine is shared, and the suite runs six pairs side by side.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator

import pytest
from hil import SCENARIOS, HilRun, run_all

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")

PERIOD_S = 0.05  # the profile's 20 Hz control tick
GNSS_TIMEOUT_S = 1.0  # SafetyConfig.gnss_timeout_s, the default in these profiles
PEOPLE_TIMEOUT_S = 1.0  # SafetyConfig.people_timeout_s
OBSTACLES_TIMEOUT_S = 1.0  # SafetyConfig.obstacles_timeout_s
JITTER_SLACK_S = 0.03  # a real-time tick may start this late on a loaded machine
WATCHDOG_S = 0.5  # the firmware's output watchdog


@pytest.fixture(scope="module")
def hil(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, HilRun]]:
    work = tmp_path_factory.mktemp("hil")
    runs = [
        HilRun("square_sbp", SCENARIOS / "square.yaml", work, gnss_format="sbp",
               drive_args=("--autostart", "--record", "drive.mcap")),
        HilRun("square_nmea", SCENARIOS / "square.yaml", work, gnss_format="nmea"),
        # a person who stands on the line: met however late drive starts (a timed crossing could be missed)
        HilRun("people_nmea", SCENARIOS / "hil" / "person_ahead.yaml", work, gnss_format="nmea"),
        HilRun("gnss_loss", SCENARIOS / "hil" / "gnss_loss.yaml", work, gnss_format="nmea"),
        HilRun("silent_people", SCENARIOS / "hil" / "silent_people.yaml", work, gnss_format="sbp"),
        HilRun("garbage_obstacles", SCENARIOS / "hil" / "garbage_obstacles.yaml", work, gnss_format="nmea"),
        HilRun("killed", SCENARIOS / "hil" / "line.yaml", work, gnss_format="sbp", kill_drive_after_s=12.0),
        HilRun("dry_run", SCENARIOS / "hil" / "line.yaml", work, gnss_format="sbp", kill_drive_after_s=4.0,
               kill_signal=signal.SIGINT, drive_args=("--autostart", "--dry-run", "--record", "dry.mcap")),
    ]
    run_all(runs)
    yield {r.name: r for r in runs}


def _completed_safely(r: HilRun) -> None:
    d, s = r.drive_summary, r.sim_summary
    assert d is not None and r.drive_code == 0, r.drive_err
    brief = {k: d.get(k) for k in ("result", "goals_reached", "goals_total", "stops", "stop_events", "link")}
    truth = {k: s.get(k) for k in ("completed", "goals_reached", "collisions", "unsafe_events", "ended_by",
                                   "min_person_distance_m", "distance_m")}
    assert d["result"] == "done" and d["completed"] is True and d["goals_reached"] == d["goals_total"], brief
    assert s["completed"] is True and s["goals_reached"] == s["goals_total"], truth
    assert s["collisions"] == 0 and s["unsafe_events"] == 0, truth
    assert d["link"]["loss_events"] == 0 and d["link"]["acked"] > 0.9 * d["ticks"], brief


@pytest.mark.parametrize("name", ["square_sbp", "square_nmea"])
def test_the_square_completes_over_the_real_interfaces_with_centimetre_truth_error(
    hil: dict[str, HilRun], name: str
) -> None:
    r = hil[name]
    _completed_safely(r)
    s, d = r.sim_summary, r.drive_summary
    assert d is not None
    assert s["goals_total"] == 4 and s["cte_mean_m"] <= 0.03
    assert s["cte_p95_m"] <= 0.06
    assert 31.0 <= s["distance_m"] <= 33.0  # four 8 m sides
    assert d["drivers"]["gnss"]["accepted"] > 500 and d["drivers"]["gnss"]["rejected"] == {}
    for key in ("ticks", "overruns", "tick_p50_ms", "tick_p99_ms", "tick_max_ms", "period_jitter_p99_ms"):
        assert d[key] is not None
    if r.gnss_format == "nmea":
        assert "imu" in d["drivers"]  # an NMEA receiver has no IMU: it comes on its own SBP stream


def test_a_person_on_the_line_stops_the_machine_over_the_real_interfaces_with_no_unsafe_event(
    hil: dict[str, HilRun],
) -> None:
    r = hil["people_nmea"]
    _completed_safely(r)
    assert r.drive_summary is not None and r.drive_summary["stops"].get("person", 0) >= 1
    assert r.sim_summary["min_person_distance_m"] > 5.0  # never inside the stop radius


def test_closing_the_gnss_stream_stops_within_the_timeout_plus_a_tick_and_the_run_completes(
    hil: dict[str, HilRun],
) -> None:
    r = hil["gnss_loss"]
    _completed_safely(r)
    d = r.drive_summary
    assert d is not None
    stop = d["stop_events"][0]  # with NMEA the IMU and compass have their own port, which stays up
    assert stop["stop"] == "stale_gnss"
    assert GNSS_TIMEOUT_S < stop["gnss_age_s"] <= GNSS_TIMEOUT_S + PERIOD_S + JITTER_SLACK_S
    assert d["drivers"]["gnss"]["reopens"] >= 1 and d["drivers"]["gnss"]["errors"] >= 1
    assert r.sim_summary["connections"]["gnss"] >= 2  # drive came back on its own


def test_a_silent_person_detector_stops_the_machine_within_its_timeout(hil: dict[str, HilRun]) -> None:
    r = hil["silent_people"]
    _completed_safely(r)
    d = r.drive_summary
    assert d is not None
    stop = next(e for e in d["stop_events"] if e["stop"] == "stale_people")
    assert PEOPLE_TIMEOUT_S < stop["people_age_s"] <= PEOPLE_TIMEOUT_S + PERIOD_S + JITTER_SLACK_S
    assert d["drivers"]["people"]["reopens"] == 0  # silent, not disconnected


def test_garbage_on_the_obstacle_stream_gives_the_stale_obstacles_stop(hil: dict[str, HilRun]) -> None:
    r = hil["garbage_obstacles"]
    _completed_safely(r)
    d = r.drive_summary
    assert d is not None
    stop = next(e for e in d["stop_events"] if e["stop"] == "stale_obstacles")
    assert OBSTACLES_TIMEOUT_S < stop["obstacles_age_s"] <= OBSTACLES_TIMEOUT_S + PERIOD_S + JITTER_SLACK_S
    assert sum(d["drivers"]["obstacles"]["rejected"].values()) >= 10  # the noise was read and refused


def test_killing_drive_mid_leg_lets_the_firmware_watchdog_zero_the_outputs(hil: dict[str, HilRun]) -> None:
    r = hil["killed"]
    assert r.killed and r.drive_code == -9
    s = r.sim_summary
    assert s["completed"] is False and 5.0 < s["distance_m"] < 39.0  # stopped mid-leg
    moving = [e for e in s["watchdog_events"] if e["levels_before"] != [0, 0]]
    assert len(moving) == 1, s["watchdog_events"]
    assert WATCHDOG_S <= moving[0]["after_last_command_s"] <= WATCHDOG_S + 0.02  # the 10 ms physics step
    assert "watchdog zeroed the outputs" in r.sim_err


def test_a_record_of_the_machine_replays_with_no_differing_tick(hil: dict[str, HilRun]) -> None:
    from forestnav.record.replay import replay

    r = hil["square_sbp"]
    assert r.drive_summary is not None
    result = replay(r.dir / "drive.mcap")
    assert result.compared == r.drive_summary["ticks"] and result.first_difference is None


def test_a_dry_run_opens_no_link_prints_and_records_the_levels_and_ends_cleanly_on_ctrl_c(
    hil: dict[str, HilRun],
) -> None:
    from forestnav.record.reader import read_record

    r = hil["dry_run"]
    d = r.drive_summary
    assert r.drive_code == 0 and d is not None and d["result"] == "interrupted" and d["stopped_by"] == "SIGINT"
    assert d["link"]["dry_run"] is True and d["link"]["nonzero_commands"] > 20
    printed = [ln for ln in r.drive_out.splitlines() if ln.startswith("dry-run t=")]
    assert len(printed) >= 2 and any("levels left    0" not in ln for ln in printed)
    s = r.sim_summary
    assert s["mcu_frames"] == 0 and s["distance_m"] < 0.01  # nothing reached the microcontroller; nothing moved
    rec = read_record(r.dir / "dry.mcap")
    moving = (rec.ticks["cmd_left_level"] != 0) | (rec.ticks["cmd_right_level"] != 0)
    assert rec.n_ticks == d["ticks"] and int(moving.sum()) == d["link"]["nonzero_commands"]
