"""Simulated-sensor ray-casting: ms per VLP-16 scan, numba kernels against plain vectorised numpy.

    .venv/bin/python benchmarks/sim_sensors.py [--repeat 5] [--poses 12]

On the same rays (16 rings x 1800 columns from one origin, in the local frame) and the same scene:
- `scan_numba`: `raycast.cast_scan`, the LiDAR kernel with per-shape azimuth culling;
- `rays_numba`: `raycast.cast_rays`, the general kernel (brute force over the shapes within range);
- `rays_numpy`: `raycast.cast_rays_numpy`, the peer: rays x shapes broadcast in numpy, no culling;
- `sample_numba`: the whole `Vlp16Model.sample` (cast, dust, dropouts, noise, the float32 cloud);
- `crop_*`: a depth-camera crop (64 x 64 = 4096 rays) with the general kernel and with numpy.
Scenes: `scenarios/complex.yaml` (4 obstacles) with one person, and a synthetic forest (300 trunks, 6 boxes,
3 people on 100 m x 100 m). Poses: points along the complex mission's legs, facing along them, with a little
roll and pitch (the sensor is tilted), the sensor at least 1 m clear of every bounding circle. Per pose
the median over --repeat rounds in which the peers take turns (see `median_ms`), after an untimed warm-up;
then the median over poses. Every cast is checked against the numpy oracle (max range difference reported).
`budget_share_at_50x` is the share of the wall time a 50x-real-time run has per scan (0.1 s / 50 = 2 ms)
that one `sample` takes.
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.config.profile import SensorMount
from forestnav.sim import raycast
from forestnav.sim.lidar import Vlp16Config, Vlp16Model, rotation_zyx, sensor_pose
from forestnav.sim.raycast import Scene
from forestnav.sim.scenario import load_scenario
from forestnav.sim.world import World, box, circle

ROOT = Path(__file__).resolve().parents[1]
MOUNT = SensorMount(fwd_m=0.9, up_m=1.5)  # the profile's default LiDAR mount


def forest(rng: np.random.Generator) -> World:
    trees = [circle(float(x), float(y), float(r), float(h)) for x, y, r, h in zip(
        rng.uniform(-50, 50, 300), rng.uniform(-50, 50, 300), rng.uniform(0.1, 0.5, 300), rng.uniform(4, 20, 300),
        strict=True) if math.hypot(x, y) > 3.0]
    boxes = [box(float(x), float(y), 3.0, 1.5, float(a)) for x, y, a in zip(
        rng.uniform(-40, 40, 6), rng.uniform(-40, 40, 6), rng.uniform(-3, 3, 6), strict=True)]
    return World(trees + boxes, [])


def poses_along(waypoints: list[tuple[float, float]], n: int, worlds: list[World]) -> list[tuple[float, float, float]]:
    """n poses spread along the legs, facing along them, whose sensor stands at least 1 m outside every
    obstacle's bounding circle (the legs cross obstacles the planner would steer round; a sensor inside a
    bounding circle tests that shape on every column, the costly case a machine meets only beside a rock)."""
    legs = list(itertools.pairwise(waypoints))
    out: list[tuple[float, float, float]] = []
    m = 4 * n
    for k in range(m):
        (x0, y0), (x1, y1) = legs[k % len(legs)]
        f = (k // len(legs) + 0.5) / math.ceil(m / len(legs))
        x, y, yaw = x0 + f * (x1 - x0), y0 + f * (y1 - y0), math.atan2(y1 - y0, x1 - x0)
        sx, sy = x + MOUNT.fwd_m * math.cos(yaw), y + MOUNT.fwd_m * math.sin(yaw)
        if all(ob.distance_to_point(sx, sy) > 1.0 for w in worlds for ob in w.obstacles):
            out.append((x, y, yaw))
    return out[:: max(1, len(out) // n)][:n]


def median_ms(fns: dict[str, Callable[[], Any]], repeat: int) -> dict[str, float]:
    """Median ms per call. Peers take turns in blocks of calls, round by round; the first call of a block is
    not counted (it pays for the caches the previous peer evicted: numpy's rays x shapes arrays run to tens
    of MB), so each figure is the steady state of back-to-back scans. numpy peers run 2-call blocks."""
    for f in fns.values():
        f()  # untimed warm-up
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeat):
        for k, f in fns.items():
            for j in range(2 if k.endswith("numpy") else 6):
                t0 = time.perf_counter()
                f()
                if j:
                    times[k].append((time.perf_counter() - t0) * 1e3)
    return {k: statistics.median(v) for k, v in times.items()}


def bench_scene(name: str, scene: Scene, people: np.ndarray, poses: list[tuple[float, float, float]],
                repeat: int) -> dict[str, Any]:
    cfg = Vlp16Config()
    model = Vlp16Model(cfg, scene, np.random.default_rng(1))
    cam_dirs = np.stack(np.meshgrid(np.linspace(-0.4, 0.4, 64), np.linspace(-0.3, 0.3, 64)), -1).reshape(-1, 2)
    cam_dirs = np.column_stack([np.ones(len(cam_dirs)), cam_dirs])
    cam_dirs /= np.linalg.norm(cam_dirs, axis=1, keepdims=True)
    per_pose: list[dict[str, float]] = []
    worst = 0.0
    points = []
    for k, (x, y, yaw) in enumerate(poses):
        roll, pitch = 0.04 * math.sin(1.7 * k), 0.05 * math.cos(1.3 * k)
        origin, rot = sensor_pose(x, y, yaw, roll, pitch, 0.0, MOUNT)
        dirs = raycast.scan_world_dirs(model.pattern, rot)
        crop = cam_dirs @ rotation_zyx(yaw, pitch + 0.2, roll).T
        scan = raycast.cast_scan(scene, origin, rot, model.pattern, people, cfg.max_range_m)[0]
        oracle = raycast.cast_rays_numpy(scene, origin, dirs, people, cfg.max_range_m)[0]
        fin = np.isfinite(oracle)
        if not np.array_equal(fin, np.isfinite(scan)):
            raise SystemExit(f"{name}: the numba scan and the numpy oracle disagree on which rays hit")
        worst = max(worst, float(np.abs(scan[fin] - oracle[fin]).max(initial=0.0)))
        points.append(len(model.sample(0.0, origin, rot, people).ring))
        per_pose.append(median_ms({
            "scan_numba": partial(raycast.cast_scan, scene, origin, rot, model.pattern, people, 100.0),
            "rays_numba": partial(raycast.cast_rays, scene, origin, dirs, people, 100.0),
            "rays_numpy": partial(raycast.cast_rays_numpy, scene, origin, dirs, people, 100.0),
            "sample_numba": partial(model.sample, 0.0, origin, rot, people),
            "crop_numba": partial(raycast.cast_rays, scene, origin, crop, people, 15.0),
            "crop_numpy": partial(raycast.cast_rays_numpy, scene, origin, crop, people, 15.0),
        }, repeat))
    ms = {k: statistics.median(p[k] for p in per_pose) for k in per_pose[0]}
    return {
        "scene": name,
        "shapes": len(scene.cylinders) + len(scene.prisms),
        "people": len(people),
        "rays_per_scan": model.rays_per_scan,
        "points_per_scan_median": statistics.median(points),
        **{f"{k}_ms": round(v, 4) for k, v in ms.items()},
        "ratio_numpy_over_scan_numba": round(ms["rays_numpy"] / ms["scan_numba"], 1),
        "ratio_numpy_over_rays_numba": round(ms["rays_numpy"] / ms["rays_numba"], 1),
        "ratio_crop_numpy_over_numba": round(ms["crop_numpy"] / ms["crop_numba"], 1),
        "budget_share_at_50x": round(ms["sample_numba"] / (1e3 / cfg.rate_hz / 50.0), 3),
        "max_abs_range_diff_m": worst,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--poses", type=int, default=12)
    args = ap.parse_args()
    t0 = time.perf_counter()
    raycast.warm_up()
    warm_s = time.perf_counter() - t0
    sc = load_scenario(ROOT / "scenarios" / "complex.yaml")
    complex_world = World(list(sc.world.obstacles), [])
    woods = forest(np.random.default_rng(5))
    legs = [(sc.start.x_m, sc.start.y_m), *sc.waypoints]
    rng = np.random.default_rng(6)
    results = [
        bench_scene("complex.yaml", Scene.from_world(complex_world), np.array([[4.0, -3.0]]),
                    poses_along(legs, args.poses, [complex_world]), args.repeat),
        bench_scene("forest-300", Scene.from_world(woods, (0.0, 0.03, -0.02)), rng.uniform(-10, 10, (3, 2)),
                    poses_along(legs, args.poses, [woods]), args.repeat),
    ]
    print(json.dumps({"warm_up_s": round(warm_s, 3), "repeat": args.repeat, "poses": args.poses,
                      "results": results}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
