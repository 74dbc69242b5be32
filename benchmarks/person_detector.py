"""Person detectors on real video: recall, precision and time per frame on hand-labelled frames of vtest.avi.

The frames are those labelled in tests/data/vtest/labels.json (see the README there), read from Debian's
opencv-doc copy of OpenCV's vtest.avi. A detection matches a label when IoU >= 0.3 or the label's centre lies
inside it, one to one (`match_boxes`). Rows: the default detector (`PeopleConfig()`: HOG on the frame enlarged
to 1152 px, then NMS) and the peer, OpenCV's HOG people detector at its own `detectMultiScale` defaults on
the full frame. Times are wall clock per frame over `--repeat` passes, OpenCV on one thread so that the
two rows share the machine alike; the ratio default / peer is what to compare across machines. Prints one
JSON object.

    .venv/bin/python benchmarks/person_detector.py [--video PATH] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.core.types import PixelBox
from forestnav.perception.people import DETECTORS, PeopleConfig, match_boxes

ROOT = Path(__file__).resolve().parents[1]
LABELS = ROOT / "tests" / "data" / "vtest" / "labels.json"
VIDEO = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")


def read_frames(video: Path, indices: set[int]) -> dict[int, Any]:
    """The frames at `indices`, decoded in order (seeking in this MPEG-4 part 2 file is not relied upon)."""
    import cv2

    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise SystemExit(f"{video}: cannot be opened as a video")
    out: dict[int, Any] = {}
    i = 0
    while len(out) < len(indices) and cap.grab():
        if i in indices:
            ok, frame = cap.retrieve()
            if not ok:
                raise SystemExit(f"{video}: frame {i} cannot be decoded")
            out[i] = frame
        i += 1
    cap.release()
    if len(out) != len(indices):
        raise SystemExit(f"{video}: has {i} frames, labels need {sorted(indices - out.keys())}")
    return out


def opencv_default() -> Callable[[Any], list[PixelBox]]:
    """The peer: OpenCV's HOG people detector with detectMultiScale's own defaults, full frame."""
    import cv2

    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(np.asarray(cv2.HOGDescriptor.getDefaultPeopleDetector(), dtype=np.float32))

    def detect(image: Any) -> list[PixelBox]:
        rects, _ = hog.detectMultiScale(image)
        return [PixelBox(float(x), float(y), float(x + w), float(y + h)) for x, y, w, h in rects]

    return detect


def evaluate(
    detect: Callable[[Any], list[PixelBox]], frames: dict[int, Any], labels: dict[int, list[list[float]]], repeat: int
) -> dict[str, float]:
    found = matched = labelled = 0
    times_ms: list[float] = []
    for rep in range(repeat):
        for k in sorted(frames):
            t0 = time.perf_counter()
            boxes = detect(frames[k])
            times_ms.append(1000.0 * (time.perf_counter() - t0))
            if rep == 0:
                dets = [(b.u0, b.v0, b.u1, b.v1) for b in boxes]
                matched += len(match_boxes(dets, labels[k]))
                found += len(dets)
                labelled += len(labels[k])
    return {
        "recall": matched / labelled,
        "precision": matched / found if found else float("nan"),
        "matched": matched,
        "detections": found,
        "labels": labelled,
        "ms_p50": float(np.percentile(times_ms, 50)),
        "ms_p99": float(np.percentile(times_ms, 99)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--video", type=Path, default=VIDEO)
    ap.add_argument("--labels", type=Path, default=LABELS)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    if not args.video.is_file():
        print(f"{args.video}: not found (Debian/Ubuntu: apt-get install opencv-doc)", file=sys.stderr)
        return 2
    import cv2

    cv2.setNumThreads(1)
    doc = json.loads(args.labels.read_text())
    labels = {int(k): v for k, v in doc["frames"].items()}
    frames = read_frames(args.video, set(labels))
    cfg = PeopleConfig()
    default = DETECTORS.create(cfg.detector, cfg)
    rows = {
        "default_hog": evaluate(default.detect, frames, labels, args.repeat),
        "opencv_default_hog": evaluate(opencv_default(), frames, labels, args.repeat),
    }
    a, b = rows["default_hog"], rows["opencv_default_hog"]
    result = {
        "video": str(args.video),
        "frames": len(frames),
        "labels": a["labels"],
        "repeat": args.repeat,
        "config": {
            "resize_width_px": cfg.hog_resize_width_px,
            "win_stride_px": cfg.hog_win_stride_px,
            "padding_px": cfg.hog_padding_px,
            "scale": cfg.hog_scale,
        },
        **rows,
        "ratio_default_over_opencv": {
            "ms_p50": a["ms_p50"] / b["ms_p50"],
            "ms_p99": a["ms_p99"] / b["ms_p99"],
            "recall": a["recall"] / b["recall"],
        },
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
