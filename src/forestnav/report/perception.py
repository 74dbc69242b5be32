"""The report's perception page: what the LiDAR and the camera pipelines saw, from a recorded run.

It reads the record's perception channels in one pass (`/lidar/boxes` and `/people/detections`, one message
per scan or frame; `/lidar/points` and `/perception/boxes`, at most one scan a second) and keeps counts per
message and the last scan, so memory stays bounded whatever the run's length. `perception.html` shows
- boxes per LiDAR scan and people per camera frame over time, with the nearest person's range;
- a bird's-eye view of the last recorded scan with the boxes found in it, over the mission's obstacles;
- the run summary's `perception` counters (scans, rejected clouds and frames, processing time).
"""

from __future__ import annotations

import base64
import html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.record import sink as S

TOPICS = (S.T_BOXES, S.T_PEOPLE, S.T_CLOUD, S.T_SCENE_BOXES)


@dataclass
class PerceptionDigest:
    box_t_s: list[float] = field(default_factory=list)
    box_counts: list[int] = field(default_factory=list)
    people_t_s: list[float] = field(default_factory=list)
    people_counts: list[int] = field(default_factory=list)
    nearest_person_m: list[float] = field(default_factory=list)
    clouds: int = 0
    last_cloud: dict[str, Any] | None = None  # the last recorded scan: its pose and points (N, 3) in the local frame
    last_boxes: list[dict[str, Any]] = field(default_factory=list)  # the cubes found nearest that scan's time

    @property
    def has_raw(self) -> bool:
        return self.clouds > 0


def _quat_yaw(q: dict[str, float]) -> float:
    return 2.0 * math.atan2(q["z"], q["w"])


def digest_perception(record: str | Path) -> PerceptionDigest:
    """One pass over the record's perception channels (RecordError-free: the main report read it first)."""
    from mcap.reader import make_reader

    d = PerceptionDigest()
    with open(record, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(topics=list(TOPICS), log_time_order=False):
            m = json.loads(message.data)
            t = message.log_time * 1e-9
            if channel.topic == S.T_BOXES:
                d.box_t_s.append(t)
                d.box_counts.append(len(m["boxes"]))
            elif channel.topic == S.T_PEOPLE:
                d.people_t_s.append(t)
                d.people_counts.append(len(m["people"]))
                d.nearest_person_m.append(min((math.hypot(p["x_m"], p["y_m"]) for p in m["people"]), default=math.nan))
            elif channel.topic == S.T_CLOUD:
                d.clouds += 1
                pts = np.frombuffer(base64.b64decode(m["data"]), dtype="<f4").reshape(-1, 3)
                pose = m["pose"]
                yaw = _quat_yaw(pose["orientation"])
                c, s = math.cos(yaw), math.sin(yaw)
                x0, y0 = pose["position"]["x"], pose["position"]["y"]
                world = np.column_stack((x0 + c * pts[:, 0] - s * pts[:, 1], y0 + s * pts[:, 0] + c * pts[:, 1],
                                         pts[:, 2]))
                d.last_cloud = {"t_s": t, "x_m": x0, "y_m": y0, "yaw_rad": yaw, "points": world}
                d.last_boxes = []
            elif channel.topic == S.T_SCENE_BOXES and d.last_cloud is not None and not d.last_boxes:
                d.last_boxes = [cube for ent in m["entities"] for cube in ent["cubes"]]  # the scan's own boxes
    return d


def _counts_figure(d: PerceptionDigest, path: Path) -> None:
    from forestnav.report.figures import _plt, _save

    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    if d.box_t_s:
        a1.step(d.box_t_s, d.box_counts, where="post", lw=0.8, color="tab:green")
    a1.set_ylabel("boxes per LiDAR scan")
    a1.grid(alpha=0.3)
    if d.people_t_s:
        a2.step(d.people_t_s, d.people_counts, where="post", lw=0.8, color="tab:red", label="people per frame")
        a2b = a2.twinx()
        a2b.plot(d.people_t_s, d.nearest_person_m, ".", ms=2, color="tab:purple")
        a2b.set_ylabel("nearest person (m)", color="tab:purple")
    a2.set_ylabel("people per camera frame")
    a2.set_xlabel("time (s)")
    a2.grid(alpha=0.3)
    fig.suptitle("What perception reported, message by message")
    _save(fig, path)


def _scan_figure(d: PerceptionDigest, mission: dict[str, Any] | None, path: Path) -> None:
    from forestnav.report.figures import _plt, _save

    plt = _plt()
    c = d.last_cloud
    assert c is not None
    fig, ax = plt.subplots(figsize=(7, 7))
    pts = c["points"]
    near = np.hypot(pts[:, 0] - c["x_m"], pts[:, 1] - c["y_m"]) < 30.0
    sc = ax.scatter(pts[near, 0], pts[near, 1], c=pts[near, 2], s=0.3, cmap="viridis", vmin=-0.5, vmax=3.0)
    fig.colorbar(sc, ax=ax, label="height in the sensor's frame (m)", shrink=0.7)
    for ob in (mission or {}).get("obstacles", []):
        xy = np.asarray(ob + ob[:1])
        ax.plot(xy[:, 0], xy[:, 1], color="saddlebrown", lw=1.2)
    for cube in d.last_boxes:
        p, q, size = cube["pose"]["position"], cube["pose"]["orientation"], cube["size"]
        yaw = _quat_yaw(q)
        cy, sy = math.cos(yaw), math.sin(yaw)
        hl, hw = 0.5 * size["x"], 0.5 * size["y"]
        corners = [(p["x"] + cy * a - sy * b, p["y"] + sy * a + cy * b)
                   for a, b in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw), (hl, hw))]
        ax.plot(*zip(*corners, strict=True), color="tab:red", lw=1.0)
    ax.plot([c["x_m"]], [c["y_m"]], "k^", ms=8)
    ax.set_aspect("equal")
    ax.set_xlim(c["x_m"] - 25, c["x_m"] + 25)
    ax.set_ylim(c["y_m"] - 25, c["y_m"] + 25)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"Last recorded scan (t = {c['t_s']:.1f} s): points, boxes found (red), obstacles (brown)")
    _save(fig, path)


def _rows(summary: dict[str, Any]) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []

    def walk(prefix: str, v: Any) -> None:
        if isinstance(v, dict):
            for k, sub in v.items():
                walk(f"{prefix}.{k}" if prefix else str(k), sub)
        else:
            out.append((prefix, f"{v:.3g}" if isinstance(v, float) else str(v)))

    walk("", summary)
    return out


def write_perception_page(record: str | Path, out: Path, summary: dict[str, Any] | None,
                          mission: dict[str, Any] | None) -> Path | None:
    """perception.html and its figures beside the report, or None when the run had no perception to show."""
    d = digest_perception(record)
    counters = (summary or {}).get("perception") or {}
    if not d.has_raw and not counters:
        return None
    e = html.escape
    _counts_figure(d, out / "perception_counts.png")
    figs = ['<figure><img src="perception_counts.png" alt="boxes and people per message"><figcaption>Boxes per'
            ' LiDAR scan, people per camera frame and the nearest person</figcaption></figure>']
    if d.last_cloud is not None:
        _scan_figure(d, mission, out / "perception_scan.png")
        figs.append('<figure><img src="perception_scan.png" alt="last scan"><figcaption>The last recorded scan,'
                    ' seen from above</figcaption></figure>')
    rows = "\n".join(f"<tr><th>{e(k)}</th><td>{e(v)}</td></tr>" for k, v in _rows(counters)) or (
        "<tr><td>no counters in the summary</td></tr>")
    page = out / "perception.html"
    page.write_text(f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>forestnav perception</title>
<style>body {{ font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1000px; color: #222; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }}
img {{ max-width: 100%; border: 1px solid #ddd; }}</style></head><body>
<h1>Perception</h1>
<p><a href="index.html">Back to the run report</a>. {len(d.box_t_s)} LiDAR box messages, {len(d.people_t_s)} people
messages, {d.clouds} scans recorded (at most one a second).</p>
{''.join(figs)}
<h2>Counters</h2>
<table>{rows}</table>
</body></html>
""", encoding="utf-8")
    return page
