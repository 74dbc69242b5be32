"""The simulator's live dashboard, driven in Debian's Chromium by Playwright, and its token check off loopback."""

from __future__ import annotations

import json
import threading
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import pytest

from forestnav.dashboard.server import Dashboard, DashboardStopped, needs_token
from forestnav.dashboard.view import view_from_scenario
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "out" / "test-artifacts"
ESTOP_BOUND_S = 0.5  # the bound: E-STOP to zero speed on the page


class LiveRun:
    """A dashboard on a free port with the square mission stepping in real time in a thread of its own."""

    def __init__(
        self, host: str = "127.0.0.1", speed: float = 1.0, scenario: str = "square.yaml", token: str | None = None
    ) -> None:
        self.scenario = load_scenario(ROOT / "scenarios" / scenario)
        self.dash = Dashboard(view_from_scenario(self.scenario), host=host, port=0, speed=speed, token=token)
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        d = self.dash
        try:
            result = simulate(
                self.scenario, on_tick=d.on_tick, on_measurements=d.on_measurements, estop_source=d.estop_source
            )
            d.finish(result.summary, None)
        except DashboardStopped:
            pass
        except BaseException as err:
            self.error = err

    def __enter__(self) -> LiveRun:
        self.dash.start()
        self.thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.dash.stop()
        self.thread.join(10.0)
        assert self.error is None, self.error


def near_miss(token: str) -> str:
    """The token with its last character changed, so never the token itself."""
    return token[:-1] + ("y" if token.endswith("x") else "x")


WAIT_STATE = """([key, op, value, timeoutMs]) => new Promise((resolve, reject) => {
  const t0 = performance.now();
  const check = () => {
    const st = window.forestnav && window.forestnav.state;
    const v = st ? st[key] : undefined;
    const ok = v !== undefined && v !== null && (op === ">" ? v > value : op === "<" ? v < value : v === value);
    if (ok) return resolve(st);
    if (performance.now() - t0 > timeoutMs) return reject(new Error(`timeout waiting for ${key} ${op} ${value}: ${v}`));
    setTimeout(check, 5);
  };
  check();
})"""

# Click E-STOP, then poll the state the page shows every 5 ms: when does the commanded speed read zero
# (with both track levels zero), and when does the machine's own speed fall below 0.05 m/s?
ESTOP_TIMING = """() => new Promise((resolve, reject) => {
  const t0 = performance.now();
  let cmdZeroMs = null, zeroAtSimS = null;
  document.getElementById("estop").click();
  const check = () => {
    const st = window.forestnav.state, now = performance.now() - t0;
    if (cmdZeroMs === null && st.v_cmd_mps === 0 && st.w_cmd_radps === 0 && st.levels[0] === 0 && st.levels[1] === 0
        && window.forestnav.lastMessageAt > t0) { cmdZeroMs = now; zeroAtSimS = st.t_s; }
    if (cmdZeroMs !== null && Math.abs(st.v_mps) < 0.05)
      return resolve({cmdZeroMs, stillMs: now, v: st.v_mps, stillSimS: st.t_s - zeroAtSimS});
    if (now > 5000) return reject(new Error("no stop within 5 s: " + JSON.stringify(st)));
    setTimeout(check, 5);
  };
  check();
})"""


def test_page_shows_the_run_estop_stops_the_tractor_and_reset_lets_it_go_on(browser_page: Any) -> None:
    page = browser_page
    with LiveRun() as run:
        page.goto(run.dash.url)
        page.wait_for_function("window.forestnav && window.forestnav.messages > 0", timeout=10_000)
        assert page.title().startswith("forestnav")
        # the simulator runs from the first tick: no START or PAUSE, no runtime state
        assert page.is_hidden("#start") and page.is_hidden("#pause") and page.is_hidden("#runstate")
        assert page.evaluate("window.forestnav.state.run_state") is None
        assert page.inner_text("#tlabel") == "sim time"
        moving = page.evaluate(WAIT_STATE, ["v_cmd_mps", ">", 0.3, 15_000])
        assert moving["action"] == "go" and moving["fix_mode"] == "rtk_fixed"
        x_before = page.evaluate(WAIT_STATE, ["v_mps", ">", 0.3, 10_000])["x_m"]
        assert x_before > 0.1  # the tractor has left the start towards (8, 0)
        assert page.inner_text("#fix") == "rtk_fixed"

        timing = page.evaluate(ESTOP_TIMING)
        print(
            f"\nE-STOP: commanded speed and track levels zero on the page after {timing['cmdZeroMs']:.0f} ms;"
            f" machine speed below 0.05 m/s after {timing['stillMs']:.0f} ms"
            f" ({1000 * timing['stillSimS']:.0f} ms simulated; bound {1000 * ESTOP_BOUND_S:.0f} ms)"
        )
        assert timing["cmdZeroMs"] <= 1000 * ESTOP_BOUND_S
        # the machine itself: from the first zero command to under 0.05 m/s, in simulated time (load cannot skew it)
        assert timing["stillSimS"] <= ESTOP_BOUND_S, timing
        stopped = page.evaluate("window.forestnav.state")
        assert stopped["action"] == "stop" and stopped["reason"] == "estop" and stopped["estop_pressed"] is True
        assert "stop" in page.inner_text("#action")
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "dashboard-estop.png"))
        page.wait_for_timeout(600)  # stays stopped while the button is latched
        held = page.evaluate("window.forestnav.state")
        assert held["v_cmd_mps"] == 0.0 and abs(held["x_m"] - stopped["x_m"]) < 0.05

        page.click("#reset")
        going = page.evaluate(WAIT_STATE, ["v_cmd_mps", ">", 0.2, 10_000])
        assert going["action"] == "go" and going["estop_pressed"] is False
        page.evaluate(WAIT_STATE, ["x_m", ">", held["x_m"] + 0.3, 10_000])  # it goes on along the line
        page.screenshot(path=str(ARTIFACTS / "dashboard-after-reset.png"))


def test_person_indicator_turns_red_when_someone_is_inside_the_stop_radius(browser_page: Any) -> None:
    page = browser_page
    # people_crossing: someone walks across the line 12 m ahead from 3 s on; sped up 4x to keep the test short
    with LiveRun(speed=4.0, scenario="faults/people_crossing.yaml") as run:
        page.goto(run.dash.url)
        page.wait_for_function("window.forestnav && window.forestnav.messages > 0", timeout=10_000)
        assert "alert" not in (page.get_attribute("#person", "class") or "")
        page.wait_for_function("window.forestnav.state.person_alert === true", timeout=30_000)
        page.wait_for_timeout(200)  # the page repaints on the next message
        assert "alert" in (page.get_attribute("#person", "class") or "")
        colour = page.evaluate("getComputedStyle(document.getElementById('person')).backgroundColor")
        assert colour == "rgb(211, 47, 47)"  # red
        assert page.inner_text("#person").startswith("PERSON")
        st = page.evaluate("window.forestnav.state")
        assert st["action"] in ("stop", "slow") and st["reason"] == "person"  # red whenever a person holds it back
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "dashboard-person.png"))


def test_the_token_is_required_off_loopback_and_refused_without_it() -> None:
    assert not needs_token("127.0.0.1") and not needs_token("localhost")
    assert needs_token("127.0.0.2") and needs_token("0.0.0.0")
    with LiveRun(host="127.0.0.2", speed=0.0) as run:
        d = run.dash
        assert d.token and len(d.token) >= 20
        base = f"http://127.0.0.2:{d.port}"
        for path in ("/", "/app.js", "/ws", f"/?token={near_miss(d.token)}", f"/?token={d.token[:-1]}"):
            with pytest.raises(urllib.error.HTTPError) as refused:
                urllib.request.urlopen(base + path, timeout=5)
            assert refused.value.code == 403
        with urllib.request.urlopen(f"{base}/?token={d.token}", timeout=5) as ok:
            assert ok.status == 200 and b"E-STOP" in ok.read()
        from websockets.exceptions import InvalidStatus
        from websockets.sync.client import connect

        with pytest.raises(InvalidStatus) as ws_refused:
            connect(f"ws://127.0.0.2:{d.port}/ws", open_timeout=5).close()
        assert ws_refused.value.response.status_code == 403
        with connect(f"ws://127.0.0.2:{d.port}/ws?token={d.token}", open_timeout=5) as ws:
            hello = json.loads(ws.recv(timeout=5))
            assert hello["type"] == "hello" and hello["mission"]["scenario"] == "square"
            assert len(hello["mission"]["waypoints"]) == 4


@pytest.mark.parametrize("token", ["A" * 23 + "x", "A" * 23 + "y"])
def test_a_token_one_character_off_is_refused_whatever_its_last_character(token: str) -> None:
    # the generated token ends in "x" one time in 64, when "its last character replaced by x" was the token itself
    assert near_miss(token) != token and near_miss(token)[:-1] == token[:-1]
    with LiveRun(host="127.0.0.2", speed=0.0, token=token) as run:
        base = f"http://127.0.0.2:{run.dash.port}"
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(f"{base}/?token={near_miss(token)}", timeout=5)
        assert refused.value.code == 403
        with urllib.request.urlopen(f"{base}/?token={token}", timeout=5) as ok:
            assert ok.status == 200
