"""`forestnav report` streams a record: chunks of ticks, decimated series of bounded length, running indices.

Memory is checked by what is kept, not by the clock or the RSS: the reader yields chunks of at most
`chunk_ticks` ticks, and every series the figures get has at most a bound of points whatever the
record's length (a few-MB record here, with small bounds so that they bite).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from forestnav.record.reader import RecordStream, read_record
from forestnav.record.sim import SimRecording
from forestnav.report.digest import Bands, Digest, Envelope, Indices, Thinned, digest_record
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import parse_scenario

# a straight run toward a far goal for 300 s: 6001 ticks, a record of about 5 MB
LONG = """
name: report_long
seed: 2
duration_limit_s: 300
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
waypoints:
  - [2000, 0]
gnss: {mode: rtk_fixed}
"""
SHORT = LONG.replace("duration_limit_s: 300", "duration_limit_s: 30")
BUCKETS, POINTS = 50, 100


def _record(tmp: Path, text: str, name: str) -> Path:
    path = tmp / f"{name}.mcap"
    sc = parse_scenario(text, f"{name}.yaml")
    rec = SimRecording(sc, str(path))
    result = simulate(sc, on_tick=rec.on_tick, on_measurements=rec.on_measurements)
    rec.close(result.summary)
    return path


@pytest.fixture(scope="module")
def long_record(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _record(tmp_path_factory.mktemp("long"), LONG, "long")


@pytest.fixture(scope="module")
def short_record(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _record(tmp_path_factory.mktemp("short"), SHORT, "short")


def _lengths(d: Digest) -> dict[str, int]:
    """Points of every series a figure draws."""
    out = {k: v.series()[0].size for k, v in d.series.items()}
    envelopes = {"cte": d.cte, "heading_raw": d.heading_raw, "heading_filtered": d.heading_filtered,
                 "heading_true": d.heading_true}  # fmt: skip
    out |= {k: e.series()[0].size for k, e in envelopes.items()}
    out |= {k: th.points().shape[0] for k, th in {"est": d.est, "true": d.true, "gnss": d.gnss}.items()}
    out |= {f"goal_{g}": leg.path.points().shape[0] for g, leg in d.goals.items()}
    return out


def test_the_reader_yields_chunks_of_at_most_chunk_ticks_that_add_up_to_the_whole(long_record: Path) -> None:
    assert 3e6 < long_record.stat().st_size < 1e7  # a few MB
    whole = read_record(long_record)
    stream = RecordStream(long_record, chunk_ticks=700)
    sizes, t_parts, x_parts, actions = [], [], [], []
    for c in stream.chunks():
        sizes.append(c.n_ticks)
        t_parts.append(c.ticks.get("t_s", np.zeros(0)))
        x_parts.append(c.ticks.get("true_x_m", np.zeros(0)))
        actions += c.ticks.get("action", [])
    assert whole.n_ticks == 6001 == sum(sizes) == stream.n_ticks
    assert max(sizes) == 700 and len(sizes) == 9  # 8 full chunks and the rest (601 ticks, the summary)
    np.testing.assert_array_equal(np.concatenate(t_parts), whole.ticks["t_s"])
    np.testing.assert_array_equal(np.concatenate(x_parts), whole.ticks["true_x_m"])
    assert actions == whole.ticks["action"]
    assert stream.summary == whole.summary and stream.counts == whole.counts


def test_every_plotted_series_is_bounded_whatever_the_record_length(long_record: Path, short_record: Path) -> None:
    long = digest_record(long_record, chunk_ticks=700, max_buckets=BUCKETS, max_points=POINTS)
    short = digest_record(short_record, chunk_ticks=700, max_buckets=BUCKETS, max_points=POINTS)
    assert (long.n_ticks, short.n_ticks) == (6001, 601) and long.chunks == 9
    bound = {k: 3 * (BUCKETS + 1) for k in ("cte", "heading_raw", "heading_filtered", "heading_true", *long.series)}
    for d in (long, short):
        for k, n in _lengths(d).items():
            assert n <= bound.get(k, POINTS + 1), (k, n)
    # ten times the ticks, the same bound: the long record's series are decimated, not longer
    assert long.cte.stride >= 64 and long.est.stride >= 64
    assert max(_lengths(long).values()) <= 3 * (BUCKETS + 1)


def test_decimation_keeps_the_extremes_and_the_indices_stay_exact(long_record: Path) -> None:
    whole = read_record(long_record)
    d = digest_record(long_record, chunk_ticks=700, max_buckets=BUCKETS, max_points=POINTS)
    cte = whole.ticks["cte_m"]
    scored = cte[~np.isnan(cte)]
    _, shown = d.cte.series()
    assert np.nanmax(shown) == scored.max() and np.nanmin(shown) == scored.min()
    ix = d.cte_indices.result()
    assert ix["n"] == scored.size
    assert ix["mean_m"] == pytest.approx(scored.mean(), rel=1e-12)
    assert ix["var_m2"] == pytest.approx(scored.var(), rel=1e-12)
    assert ix["p95_m"] == np.percentile(scored, 95)
    assert ix["mean_m"] == pytest.approx(whole.summary["cte_mean_m"], rel=1e-12)  # type: ignore[index]
    _, v = d.series["cmd_v_mps"].series()
    assert np.nanmax(v) == np.nanmax(whole.ticks["cmd_v_mps"]) == d.maxima["cmd_v_mps"]
    assert d.gnss.n == whole.counts["/gnss/fix"] and d.stopped.n == whole.ticks["action"].count("stop")


def test_envelope_of_a_million_samples_has_at_most_3_per_bucket_and_keeps_gaps_and_peaks() -> None:
    rng = np.random.default_rng(5)
    t = np.arange(1_000_000) * 0.05
    v = rng.normal(size=t.size)
    v[400_000:420_000] = np.nan  # an untracked stretch
    v[777_777] = 50.0  # one spike
    env = Envelope(max_buckets=100)
    for a in range(0, t.size, 65_536):
        env.add(t[a : a + 65_536], v[a : a + 65_536])
    ts, vs = env.series()
    assert ts.size <= 303 and env.stride == 16384
    assert np.nanmax(vs) == 50.0 and np.nanmin(vs) == np.nanmin(v)
    assert np.all(np.diff(ts) >= 0)
    gap = np.isnan(vs)
    assert gap.any() and np.all((ts[gap] > 400_000 * 0.05 - 16384 * 0.05) & (ts[gap] < 420_000 * 0.05 + 1000))


def test_thinned_keeps_every_stride_th_point_and_the_last() -> None:
    th = Thinned(max_points=100)
    x = np.arange(10_001, dtype=float)
    for a in range(0, x.size, 777):
        th.add(x[a : a + 777], -x[a : a + 777])
    pts = th.points()
    assert th.stride == 128 and pts.shape[0] <= 101
    np.testing.assert_array_equal(pts[:-1, 0], np.arange(0, 10_001, 128))
    assert pts[-1, 0] == 10_000 and pts[-1, 1] == -10_000


def test_indices_past_the_exact_limit_use_a_sketch_within_its_relative_accuracy() -> None:
    rng = np.random.default_rng(11)
    a = np.abs(rng.normal(0.0, 0.02, size=200_000))  # cross-track distances of 2 cm scale
    ix = Indices(exact_max=10_000)
    for part in np.array_split(a, 37):
        ix.add(part)
    assert not ix.exact
    r = ix.result()
    assert r["n"] == a.size and r["max_m"] == a.max()
    assert r["mean_m"] == pytest.approx(a.mean(), rel=1e-12)
    assert r["var_m2"] == pytest.approx(a.var(), rel=1e-9)
    assert r["p95_m"] == pytest.approx(np.percentile(a, 95), rel=1.5e-3)
    assert len(ix._sketch) < 10_000  # bounded by the range's logarithm, not by the samples


def test_bands_past_the_limit_merge_and_keep_the_stops_visible() -> None:
    t = np.arange(20_000) * 0.05
    actions = np.where((np.arange(20_000) // 7) % 50 == 0, "stop", "go")  # a short stop every 350 ticks
    b = Bands(lambda v: {"stop": 3, "go": 1}.get(v, 0), max_runs=64)
    for a in range(0, t.size, 1000):
        b.add(t[a : a + 1000], list(actions[a : a + 1000]))
    runs = b.finish()
    assert len(runs) <= 64 and b.merged >= 1
    assert runs[0].t0_s == 0.0 and runs[-1].t1_s == t[-1]
    stops = [r for r in runs if r.value == "stop"]
    assert len(stops) >= 20  # of the 58 short stops, merged, still there
    events = Bands(max_runs=10, keep_first=True)
    events.add(t, list(np.where(actions == "stop", "obstacle", "")))
    assert len(events.finish()) == 10 and events.dropped == 48  # 58 stops, 10 listed
