"""`write_report(record_path, out_dir)`: index.html and its PNG figures for one recorded run."""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from forestnav.core.progress import track
from forestnav.record.writer import RecordError
from forestnav.report import figures as F
from forestnav.report.digest import Digest, digest_record


@dataclass
class Report:
    index: Path
    figures: dict[str, Path] = field(default_factory=dict)  # name -> PNG
    facts: dict[str, Any] = field(default_factory=dict)  # what each figure function returned
    pages: dict[str, Path] = field(default_factory=dict)  # name -> further HTML pages (perception)


def _cm(v: float | None) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.2f}"


def _cm2(v: float | None) -> str:
    return "n/a" if v is None else f"{1e4 * v:.3f}"


def write_report(record_path: str | Path, out_dir: str | Path, *, progress: bool = False) -> Report:
    """Read the record in one streaming pass (bounded memory, forestnav.report.digest), then draw.

    `progress` shows bars for the reading and the figures on stderr (forestnav.core.progress).
    """
    rec = digest_record(record_path, progress=progress)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RecordError(f"cannot create the report folder {out}: {err.strerror or err}") from None
    rep = Report(index=out / "index.html")
    n_goals = len(rec.mission["segments"]) if rec.mission is not None else 0
    # goal figures and rows are numbered from 1, as the navigator's notes are (goal_1 is the first waypoint)
    jobs: list[tuple[str, Any, tuple[Any, ...]]] = [("trajectory", F.trajectory, ()), ("coverage", F.coverage, ())]
    jobs += [(f"goal_{F.goal_number(g)}", F.per_goal, (g,)) for g in range(n_goals)]
    jobs += [("cte", F.cte_over_time, ()), ("speeds", F.speeds, ()), ("heading", F.heading, ()),
             ("occupancy", F.occupancy, ()), ("safety", F.safety_timeline, ())]  # fmt: skip
    for name, fn, args in track(jobs, "report: figures", enabled=progress):
        path = out / f"{name}.png"
        facts = fn(rec, *args, path)
        if facts is not None:
            rep.figures[name] = path
            rep.facts[name] = facts
    goals = [rep.facts[f"goal_{F.goal_number(g)}"] for g in range(n_goals)]
    from forestnav.report.perception import write_perception_page

    page = write_perception_page(record_path, out, rec.summary, rec.mission)
    if page is not None:
        rep.pages["perception"] = page
    rep.index.write_text(_page(rec, rep.facts["cte"], goals, rep), encoding="utf-8")
    return rep


def _coverage_facts(s: dict[str, Any], drawn: dict[str, Any] | None) -> list[tuple[str, str]]:
    """The coverage rows: the run's own figures (its summary), else those of the map drawn from the record."""
    src = s if "coverage_pct" in s else (drawn or {})
    if "coverage_pct" not in src:
        return []

    def pct(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.1f} %"

    return [
        ("coverage of the coverable target", pct(src["coverage_pct"])),
        ("uncovered, worked", f"{src['uncovered_m2']:.1f} m2 missed, {src['worked_m2']:.1f} m2 worked in the target"),
        ("overlap (worked by 2+ passes)", pct(src["overlap_pct"])),
    ]


def _page(rec: Digest, overall: dict[str, Any], goals: list[dict[str, Any]], rep: Report) -> str:
    s = rec.summary or {}
    e = html.escape
    name = rec.run_info.get("scenario", rec.path.stem)
    status = "completed" if s.get("completed") else "NOT completed"
    if rec.interrupted:
        status = "interrupted"
    elif rec.error:
        status = f"failed: {rec.error}"

    rows = [
        ("whole mission", overall),
        *((f"goal {g['goal']}", g) for g in goals),
    ]
    table = "\n".join(
        f"<tr><td>{e(label)}</td><td>{ix['n']}</td><td>{_cm(ix['mean_m'])}</td><td>{_cm(ix['max_m'])}</td>"
        f"<td>{_cm2(ix['var_m2'])}</td><td>{_cm(ix['p95_m'])}</td></tr>"
        for label, ix in rows
    )
    facts = [
        ("scenario", name),
        ("controller / planner / seed", f"{s.get('controller', '?')} / {s.get('planner', '?')} / {s.get('seed', '?')}"),
        ("status", status),
        ("goals", f"{s.get('goals_reached', '?')} of {s.get('goals_total', '?')}"),
        (
            "distance, sim time",
            f"{s.get('distance_m', float('nan')):.1f} m in {s.get('sim_time_s', float('nan')):.1f} s",
        ),
        ("collisions", s.get("collisions", "?")),
        ("min clearance to obstacles", "n/a" if s.get("min_clearance_m") is None else f"{s['min_clearance_m']:.2f} m"),
        (
            "min distance to a person",
            "n/a" if s.get("min_person_distance_m") is None else f"{s['min_person_distance_m']:.2f} m",
        ),
        ("stops", ", ".join(f"{k} {v}" for k, v in (s.get("stops") or {}).items()) or "none"),
        *_coverage_facts(s, rep.facts.get("coverage")),
        ("ticks recorded", rec.n_ticks),
    ]
    if rec.cte.stride > 1:
        facts.append(("time plots", f"decimated: min and max of every {rec.cte.stride} ticks"))
    facts_html = "\n".join(f"<tr><th>{e(k)}</th><td>{e(str(v))}</td></tr>" for k, v in facts)
    safety = rep.facts.get("safety", {})
    events = safety.get("stop_events", [])
    events_html = "\n".join(f"<tr><td>{a:.2f}</td><td>{b:.2f}</td><td>{e(r)}</td></tr>" for a, b, r in events) or (
        "<tr><td colspan=3>no stop</td></tr>"
    )
    if safety.get("stop_events_unlisted"):
        events_html += f"\n<tr><td colspan=3>and {safety['stop_events_unlisted']} more stops (see the log)</td></tr>"
    log_rows = [
        f"<tr><td>{lg['t_s']:.2f}</td><td>{e(lg['name'])}</td><td>{e(lg['message'])}</td></tr>" for lg in rec.logs
    ]
    if rec.logs_dropped:  # a long run: the first lines and the last, not all of them
        log_rows.insert(len(rec.logs_head), f"<tr><td colspan=3>... {rec.logs_dropped} lines not shown ...</td></tr>")
    logs_html = "\n".join(log_rows)

    def img(key: str, caption: str) -> str:
        if key not in rep.figures:
            return f"<p class=missing>{e(caption)}: not in this record.</p>"
        src, cap = e(rep.figures[key].name), e(caption)
        return f'<figure><img src="{src}" alt="{cap}"><figcaption>{cap}</figcaption></figure>'

    goal_imgs = "\n".join(img(f"goal_{g['goal']}", f"Goal {g['goal']}: its leg, zoomed") for g in goals)  # from 1
    occ_caption = "Occupancy grid at the end, with the path driven"
    perception_html = (
        '<h2>Perception</h2><p><a href="perception.html">What the LiDAR and the camera saw</a>: boxes and people'
        " per message, the last recorded scan and the pipelines' counters.</p>\n"
        if "perception" in rep.pages else ""
    )
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>forestnav run report: {e(name)}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1000px; color: #222; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; }}
td, th {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }}
th {{ text-align: left; background: #f4f4f4; }}
figure {{ margin: 1em 0; }} img {{ max-width: 100%; border: 1px solid #ddd; }}
figcaption {{ font-size: 0.9em; color: #555; }} .missing {{ color: #999; }}
.goals {{ display: grid; grid-template-columns: repeat(auto-fill, minmax(300px, 1fr)); gap: 0.5em; }}
</style></head><body>
<h1>Run report: {e(name)}</h1>
<p>Record <code>{e(str(rec.path))}</code>.</p>
<table>{facts_html}</table>
<h2>Cross-track indices</h2>
<p>Distance of the tractor's reference point to the straight waypoint segment, sampled each tick while tracking
and not stopped; in centimetres (variance in cm²). Goals count from 1: goal 1 is the mission's first waypoint
after the start, as in the navigator's notes and the log.</p>
<table><tr><th>part</th><th>samples</th><th>mean</th><th>max</th><th>variance</th><th>p95</th></tr>
{table}</table>
<h2>Trajectory</h2>
{img("trajectory", "The whole mission: reference segments, planned paths, driven path, GNSS fixes, stops")}
<div class=goals>{goal_imgs}</div>
<h2>Coverage</h2>
<p>The tool's footprint swept along the path, against the target (the work area, or the tool-wide swath along
each waypoint line) minus a keep-out round each obstacle: worked once, overlap (two or more passes), missed
(README, the run contract).</p>
{img("coverage", "Coverage map: worked, overlap, missed")}
<h2>Cross-track error</h2>
{img("cte", "Cross-track error over time")}
<h2>Speeds and commands</h2>
{img("speeds", "Linear and angular speed, and the track levels")}
{img("heading", "Heading: raw compass, filtered and true")}
<h2>Map</h2>
{img("occupancy", occ_caption)}
{perception_html}<h2>Safety</h2>
{img("safety", "Timeline of safety events")}
<table><tr><th>stop from [s]</th><th>to [s]</th><th>reason</th></tr>{events_html}</table>
<h2>Log</h2>
<table><tr><th>t [s]</th><th>source</th><th>message</th></tr>{logs_html}</table>
</body></html>
"""
