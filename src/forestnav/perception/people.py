"""People from a depth camera: a detector on the colour image, range and bearing from the aligned depth image,
and a confirm-and-coast tracker. `PeoplePipeline.process` turns a `CameraFrame` into `PersonDetections`.

Frames: boxes are image pixels (u right, v down); people are reported in the camera frame (x forward along the
optical axis, y left), which the navigator moves to the body frame with the camera mount (`navigator._to_body`).
Given the camera's pose in the local frame, the tracker gates in the local frame, where a standing person stays
put while the machine turns.

Detectors register by name in `DETECTORS` (kept in this module: both built-ins live here, so there is nothing to
import lazily through `plugins.BUILTIN_PLUGINS`); each factory takes a `PeopleConfig`.

A rejected frame (depth image of the wrong size, colour image missing or malformed, detector unavailable) is
counted and gives no message at all: an empty `PersonDetections` would tell the safety supervisor "nobody in
view", whereas silence lets its people timeout stop the machine.
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from forestnav.core.errors import ForestnavError
from forestnav.core.registry import Registry
from forestnav.core.types import CameraFrame, DepthImage, PersonDetection, PersonDetections, PixelBox, Pose2D
from forestnav.perception.camera import CameraIntrinsics, depth_noise_sigma_m

FloatArray = npt.NDArray[np.float64]

HOG_SCORE_MIN = 1.0 / (1.0 + math.exp(-0.3))  # logistic of an SVM margin of 0.3: measured best on vtest.avi
YOLO_SCORE_MIN = 0.25  # YOLOv5's detect.py default confidence threshold
YOLO_PAD_VALUE = 114  # the grey YOLOv5 / YOLOv8 pad their letterbox with: the model was trained on it


class PerceptionError(ForestnavError):
    """A perception library is missing or a model cannot be used."""


class DetectorModelError(PerceptionError):
    """A detector model file is missing, not ONNX, or has inputs/outputs no decoder here understands."""

    def __init__(self, source: str, problem: str) -> None:
        self.source = source
        self.problem = problem
        super().__init__(f"{source}: {problem}")


class PersonDetector(Protocol):
    """Finds people in a colour image (HxWx3 uint8 BGR) and returns their boxes in that image's pixels."""

    def detect(self, image_bgr: npt.NDArray[np.uint8]) -> list[PixelBox]: ...

    def reset(self) -> None:
        """Forget any state carried between frames (the built-ins carry none)."""
        ...


DETECTORS: Registry[PersonDetector] = Registry("person detector")


# ---------------------------------------------------------------------------------------------------- boxes


def box_iou(a: Sequence[float], b: Sequence[float]) -> float:
    """Intersection over union of two (u0, v0, u1, v1) boxes; 0 when either is empty."""
    iw = min(a[2], b[2]) - max(a[0], b[0])
    ih = min(a[3], b[3]) - max(a[1], b[1])
    if iw <= 0.0 or ih <= 0.0:
        return 0.0
    inter = iw * ih
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0.0 else 0.0


def nms(boxes: npt.ArrayLike, scores: npt.ArrayLike, iou_max: float, ios_max: float = 1.0) -> npt.NDArray[np.intp]:
    """Greedy non-maximum suppression: indices of the boxes kept, best score first (ties: input order).

    A box is suppressed by a kept one when their IoU exceeds `iou_max`, or when their intersection covers more
    than `ios_max` of the smaller box: HOG's multi-scale windows leave a large box around a small one on the
    same person, whose IoU is low. Written here because cv2.dnn.NMSBoxes has no containment test and the
    greedy loop over a few dozen boxes is short.
    """
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if b.shape[0] != s.shape[0]:
        raise ValueError(f"nms: {b.shape[0]} boxes but {s.shape[0]} scores")
    area = np.clip(b[:, 2] - b[:, 0], 0.0, None) * np.clip(b[:, 3] - b[:, 1], 0.0, None)
    order = np.argsort(-s, kind="stable")
    keep: list[int] = []
    alive = np.ones(len(order), dtype=bool)
    for rank, i in enumerate(order):
        if not alive[rank]:
            continue
        keep.append(int(i))
        rest = order[rank + 1 :]
        iw = np.clip(np.minimum(b[i, 2], b[rest, 2]) - np.maximum(b[i, 0], b[rest, 0]), 0.0, None)
        ih = np.clip(np.minimum(b[i, 3], b[rest, 3]) - np.maximum(b[i, 1], b[rest, 1]), 0.0, None)
        inter = iw * ih
        union = area[i] + area[rest] - inter
        iou = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0.0)
        smaller = np.minimum(area[i], area[rest])
        ios = np.divide(inter, smaller, out=np.zeros_like(inter), where=smaller > 0.0)
        alive[rank + 1 :] &= ~((iou > iou_max) | (ios > ios_max))
    return np.asarray(keep, dtype=np.intp)


def match_boxes(
    detections: Sequence[Sequence[float]], labels: Sequence[Sequence[float]], iou_min: float = 0.3
) -> list[tuple[int, int]]:
    """One-to-one matching of detections to labelled boxes, as many pairs as possible: (detection, label).

    A pair may match when IoU >= iou_min or the label's centre lies inside the detection (a loose box around a
    small person still finds them). The maximum matching is a linear assignment (scipy), ties towards high IoU.
    """
    from scipy.optimize import linear_sum_assignment

    if not detections or not labels:
        return []
    gain = np.zeros((len(detections), len(labels)))
    for i, d in enumerate(detections):
        for j, lab in enumerate(labels):
            iou = box_iou(d, lab)
            cu, cv = 0.5 * (lab[0] + lab[2]), 0.5 * (lab[1] + lab[3])
            if iou >= iou_min or (d[0] <= cu < d[2] and d[1] <= cv < d[3]):
                gain[i, j] = 1.0 + 1e-3 * iou  # the count of pairs first, then their overlap
    rows, cols = linear_sum_assignment(-gain)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if gain[r, c] > 0.0]


def _boxes_from_xyxy(xyxy: FloatArray, scores: FloatArray, width_px: int, height_px: int) -> list[PixelBox]:
    out = []
    for (u0, v0, u1, v1), s in zip(xyxy, scores, strict=True):
        u0c, u1c = min(max(u0, 0.0), width_px), min(max(u1, 0.0), width_px)
        v0c, v1c = min(max(v0, 0.0), height_px), min(max(v1, 0.0), height_px)
        if u1c > u0c and v1c > v0c:
            out.append(PixelBox(float(u0c), float(v0c), float(u1c), float(v1c), float(s)))
    return out


def _import_cv2() -> Any:
    try:
        import cv2
    except ImportError:
        raise PerceptionError(
            "the person detector needs OpenCV: install the 'vision' extra (pip install 'forestnav[vision]')"
        ) from None
    return cv2


def _is_bgr_image(image: Any) -> bool:
    return isinstance(image, np.ndarray) and image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8


def _check_image(image: Any) -> npt.NDArray[np.uint8]:
    if not _is_bgr_image(image):
        what = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
        raise ValueError(f"a person detector needs an HxWx3 uint8 BGR image, got {what}")
    return image


# ---------------------------------------------------------------------------------------------------- HOG


class HogDetector:
    """Dalal & Triggs (CVPR 2005) HOG features with OpenCV's default linear SVM for people (no weights to fetch).

    The SVM's 64 x 128 window was trained on people about 96 px tall, so smaller people are found only after
    enlarging the image: `resize_width_px` = 1152 makes a 1.8 m person at 10 m (78 px on an 848-px D435 image)
    106 px tall; on vtest.avi (768 px) it is a 1.5x enlargement. OpenCV groups overlapping windows
    (`group_threshold` neighbours); each group's SVM margin m becomes the score 1 / (1 + exp(-m)).
    """

    def __init__(
        self,
        *,
        resize_width_px: int | None = 1152,
        win_stride_px: int = 8,
        padding_px: int = 8,
        scale: float = 1.1,
        score_min: float = HOG_SCORE_MIN,
        iou_max: float = 0.45,
        ios_max: float = 0.8,
        group_threshold: int = 2,
    ) -> None:
        if resize_width_px is not None and resize_width_px < 64:
            raise ValueError(f"HogDetector.resize_width_px must be None or >= 64 (the window), got {resize_width_px}")
        if win_stride_px <= 0 or win_stride_px % 8:
            raise ValueError(f"HogDetector.win_stride_px must be a positive multiple of 8, got {win_stride_px}")
        if padding_px < 0:
            raise ValueError(f"HogDetector.padding_px must be >= 0, got {padding_px}")
        if not 1.0 < scale <= 2.0:
            raise ValueError(f"HogDetector.scale must be in (1, 2], got {scale}")
        if not 0.0 <= score_min < 1.0:
            raise ValueError(f"HogDetector.score_min must be in [0, 1), got {score_min}")
        if not (0.0 < iou_max <= 1.0 and 0.0 < ios_max <= 1.0):
            raise ValueError(f"HogDetector.iou_max and ios_max must be in (0, 1], got {iou_max}, {ios_max}")
        if group_threshold < 0:
            raise ValueError(f"HogDetector.group_threshold must be >= 0, got {group_threshold}")
        self._cv2 = _import_cv2()
        self._hog = self._cv2.HOGDescriptor()
        self._hog.setSVMDetector(self._cv2.HOGDescriptor.getDefaultPeopleDetector())
        self.resize_width_px = resize_width_px
        self.win_stride_px = win_stride_px
        self.padding_px = padding_px
        self.scale = scale
        self.score_min = score_min
        self.iou_max = iou_max
        self.ios_max = ios_max
        self.group_threshold = group_threshold

    def reset(self) -> None:
        return None

    def detect(self, image_bgr: npt.NDArray[np.uint8]) -> list[PixelBox]:
        image = _check_image(image_bgr)
        h, w = image.shape[:2]
        f = 1.0 if self.resize_width_px is None else self.resize_width_px / w
        if f != 1.0:
            size = (round(w * f), round(h * f))
            image = self._cv2.resize(image, size, interpolation=self._cv2.INTER_LINEAR)
        if image.shape[0] < 128 or image.shape[1] < 64:
            return []  # smaller than one detection window
        rects, margins = self._hog.detectMultiScale(
            image,
            hitThreshold=0.0,
            winStride=(self.win_stride_px, self.win_stride_px),
            padding=(self.padding_px, self.padding_px),
            scale=self.scale,
            groupThreshold=self.group_threshold,
        )
        r = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
        score = 1.0 / (1.0 + np.exp(-np.asarray(margins, dtype=np.float64).reshape(-1)))
        ok = score >= self.score_min
        r, score = r[ok], score[ok]
        xyxy = np.column_stack([r[:, 0], r[:, 1], r[:, 0] + r[:, 2], r[:, 1] + r[:, 3]]) / f
        keep = nms(xyxy, score, self.iou_max, self.ios_max)
        return _boxes_from_xyxy(xyxy[keep], score[keep], w, h)


# ---------------------------------------------------------------------------------------------------- YOLO


def yolo_layout(shape: Sequence[int]) -> str | None:
    """Layout "v5" for (1, N, 5+C) rows of (cx, cy, w, h, objectness, C class scores), "v8" for the transposed
    (1, 4+C, N) without objectness, None for anything else. The anchors outnumber the features in every export
    (25200 or 8400 at 640 px against 85 or 84), which tells the two apart."""
    if len(shape) != 3 or shape[0] != 1 or min(shape) < 1:
        return None
    _, a, b = shape
    if a >= b and b >= 6:
        return "v5"
    if b > a and a >= 5:
        return "v8"
    return None


def decode_yolo_people(output: npt.NDArray[Any], layout: str, score_min: float) -> tuple[FloatArray, FloatArray]:
    """Person boxes (N, 4) as (u0, v0, u1, v1) in the model's input pixels, and their scores, from a raw output.

    A row is a person when class 0 is its best class (YOLOv5's single-label rule); its score is objectness x
    class-0 score for v5 and the class-0 score for v8.
    """
    pred = np.asarray(output)[0]
    if layout == "v8":
        pred = pred.T
        cls = pred[:, 4:]
        score = cls[:, 0]
    elif layout == "v5":
        cls = pred[:, 5:]
        score = pred[:, 4] * cls[:, 0]
    else:
        raise ValueError(f"unknown YOLO layout {layout!r}")
    rows = np.flatnonzero(score >= score_min)  # a few rows of 25200: the argmax only on those
    rows = rows[np.argmax(cls[rows], axis=1) == 0]
    cx, cy, bw, bh = (pred[rows, k].astype(np.float64) for k in range(4))
    xyxy = np.column_stack([cx - 0.5 * bw, cy - 0.5 * bh, cx + 0.5 * bw, cy + 0.5 * bh])
    return xyxy, score[rows].astype(np.float64)


def letterbox(
    image_bgr: npt.NDArray[np.uint8], input_hw_px: tuple[int, int], cv2: Any
) -> tuple[npt.NDArray[np.float32], float, float, float]:
    """The model input (1, 3, H, W) RGB in 0..1: the image scaled to fit, centred on grey; and (scale, pad_u,
    pad_v) so that image_u = (input_u - pad_u) / scale (YOLOv5's `letterbox` with auto=False)."""
    h, w = image_bgr.shape[:2]
    in_h, in_w = input_hw_px
    r = min(in_h / h, in_w / w)
    new_w, new_h = max(1, round(w * r)), max(1, round(h * r))
    resized = image_bgr if (new_w, new_h) == (w, h) else cv2.resize(image_bgr, (new_w, new_h), cv2.INTER_LINEAR)
    pad_u, pad_v = (in_w - new_w) // 2, (in_h - new_h) // 2
    canvas = np.full((in_h, in_w, 3), YOLO_PAD_VALUE, dtype=np.uint8)
    canvas[pad_v : pad_v + new_h, pad_u : pad_u + new_w] = resized
    blob = canvas[:, :, ::-1].transpose(2, 0, 1)[None].astype(np.float32) * np.float32(1.0 / 255.0)
    return np.ascontiguousarray(blob), r, float(pad_u), float(pad_v)


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    line = text[0] if text else type(err).__name__
    return line if len(line) <= 200 else line[:197] + "..."


class OnnxYoloDetector:
    """A YOLOv5 or YOLOv8 person detector exported to ONNX, run with onnxruntime on the CPU.

    The input size comes from the model ((1, 3, H, W); pass `input_hw_px` when its H and W are symbolic); the
    output layout is read from the shape of a first run on a zero input at load, so a model no decoder here
    understands fails at start-up with `DetectorModelError`, never in the control loop.
    Source: the decoding follows Ultralytics' YOLOv5 (`utils/general.py: non_max_suppression`) and YOLOv8 output
    conventions; boxes are (cx, cy, w, h) in input pixels.
    """

    def __init__(
        self,
        model_path: str | Path,
        score_min: float = YOLO_SCORE_MIN,
        iou_max: float = 0.45,
        input_hw_px: tuple[int, int] | None = None,
        threads: int = 0,
    ) -> None:
        if not 0.0 <= score_min < 1.0:
            raise ValueError(f"OnnxYoloDetector.score_min must be in [0, 1), got {score_min}")
        if not 0.0 < iou_max <= 1.0:
            raise ValueError(f"OnnxYoloDetector.iou_max must be in (0, 1], got {iou_max}")
        src = str(model_path)
        try:
            import onnxruntime as ort
        except ImportError:
            raise PerceptionError(
                "the ONNX person detector needs onnxruntime: install the 'onnx' extra (pip install 'forestnav[onnx]')"
            ) from None
        self._cv2 = _import_cv2()
        if not Path(src).is_file():
            raise DetectorModelError(src, "no such model file")
        options = ort.SessionOptions()
        options.log_severity_level = 3  # errors only: onnxruntime's load-time warnings are not the user's problem
        if threads > 0:
            options.intra_op_num_threads = threads
        try:
            session = ort.InferenceSession(src, sess_options=options, providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime raises several pybind types (InvalidProtobuf, Fail, InvalidGraph)
            raise DetectorModelError(src, f"not a loadable ONNX model ({_first_line(err)})") from None
        inputs = session.get_inputs()
        if len(inputs) != 1:
            raise DetectorModelError(src, f"expected one image input, found {len(inputs)}")
        shape = tuple(inputs[0].shape)
        shown = "(" + ", ".join(str(d) for d in shape) + ")"
        if len(shape) != 4 or shape[1] != 3 or (isinstance(shape[0], int) and shape[0] != 1):
            raise DetectorModelError(src, f"input shape {shown} is not an image batch (1, 3, H, W)")
        if isinstance(shape[2], int) and isinstance(shape[3], int) and shape[2] > 0 and shape[3] > 0:
            hw = (shape[2], shape[3])
        elif input_hw_px is not None:
            hw = (int(input_hw_px[0]), int(input_hw_px[1]))
        else:
            raise DetectorModelError(src, f"input shape {shown} has no fixed height and width; pass input_hw_px")
        dtypes = {"tensor(float)": np.float32, "tensor(float16)": np.float16}
        if inputs[0].type not in dtypes:
            raise DetectorModelError(src, f"input type {inputs[0].type} is not float32 or float16")
        self._session = session
        self._input_name = inputs[0].name
        self._input_dtype = dtypes[inputs[0].type]
        self.input_hw_px = hw
        try:
            out = self._run(np.zeros((1, 3, *hw), dtype=np.float32))
        except Exception as err:  # any runtime failure of a foreign graph, reported once at load
            raise DetectorModelError(src, f"running the model on a zero input failed ({_first_line(err)})") from None
        layout = yolo_layout(out.shape)
        if layout is None:
            raise DetectorModelError(
                src,
                f"output shape {tuple(int(d) for d in out.shape)} is neither YOLOv5 (1, N, 5+C) nor YOLOv8 (1, 4+C, N)",
            )
        self.model_path = src
        self.layout = layout
        self.score_min = score_min
        self.iou_max = iou_max

    def _run(self, blob: npt.NDArray[np.float32]) -> npt.NDArray[Any]:
        outs = self._session.run(None, {self._input_name: blob.astype(self._input_dtype, copy=False)})
        return np.asarray(outs[0])

    def reset(self) -> None:
        return None

    def detect(self, image_bgr: npt.NDArray[np.uint8]) -> list[PixelBox]:
        image = _check_image(image_bgr)
        h, w = image.shape[:2]
        blob, r, pad_u, pad_v = letterbox(image, self.input_hw_px, self._cv2)
        xyxy, score = decode_yolo_people(self._run(blob), self.layout, self.score_min)
        xyxy = (xyxy - np.array([pad_u, pad_v, pad_u, pad_v])) / r
        keep = nms(xyxy, score, self.iou_max)
        return _boxes_from_xyxy(xyxy[keep], score[keep], w, h)


# ---------------------------------------------------------------------------------------------------- range


def range_bearing(
    box: PixelBox, depth: DepthImage, intrinsics: CameraIntrinsics, min_valid_px: int = 5
) -> tuple[float, float] | None:
    """A person's position (x_fwd_m, y_left_m) in the camera frame from their box and the aligned depth image.

    The depth is the median of the valid pixels in the box's middle 50 % of width and 20-80 % of height (the
    torso: a box's corners and edges show the background around the silhouette); the lateral offset is the box's
    centre column through the pinhole. None when fewer than `min_valid_px` pixels there have a return.
    Raises ValueError when the depth image's shape is not the intrinsics' (the pipeline counts that first).
    """
    if tuple(depth.shape) != intrinsics.shape:
        raise ValueError(f"depth image is {depth.shape} (h, w) but the intrinsics are {intrinsics.shape}")
    h, w = intrinsics.shape
    bw, bh = box.u1 - box.u0, box.v1 - box.v0
    u0 = min(max(round(box.u0 + 0.25 * bw), 0), w)
    u1 = min(max(round(box.u1 - 0.25 * bw), 0), w)
    v0 = min(max(round(box.v0 + 0.2 * bh), 0), h)
    v1 = min(max(round(box.v0 + 0.8 * bh), 0), h)
    if u1 <= u0 or v1 <= v0:
        return None
    patch = np.asarray(depth.crop(u0, v0, u1, v1), dtype=np.float32)
    valid = patch[np.isfinite(patch) & (patch > 0.0)]
    if valid.size < min_valid_px:
        return None
    x_m = float(np.median(valid))
    _, y_per_x, _ = intrinsics.pixel_ray(0.5 * (box.u0 + box.u1), 0.5 * (v0 + v1))
    return (x_m, y_per_x * x_m)


# ---------------------------------------------------------------------------------------------------- tracker


@dataclass(slots=True)
class _Track:
    x_m: float
    y_m: float
    hits: int
    misses: int = 0


class PersonTracker:
    """Confirm-after-K and coast-through-misses tracking of people as points, gated nearest neighbour.

    A new track is reported from its `confirm_hits`-th consecutive frame on, so a one-frame false detection never
    reaches the safety gate; the cost is (confirm_hits - 1) frame periods of latency for a real person (K = 2:
    67 ms at the D435's 15 fps, 33 ms at 30 fps). A confirmed track missed by the detector is still reported, at
    its last position, for up to `max_coast_frames` frames, then dropped. A detection joins the nearest track
    within its gate (metres, given per detection or `gate_m`); association is greedy by increasing distance, ties
    to the older track, then to the earlier detection, so the result is deterministic.
    Source: M-of-N confirmation and gated nearest-neighbour association (Blackman & Popoli 1999, "Design and
    Analysis of Modern Tracking Systems", ch. 6-7), with M = N = K here.
    """

    def __init__(self, confirm_hits: int = 2, max_coast_frames: int = 2, gate_m: float = 1.0) -> None:
        if confirm_hits < 1:
            raise ValueError(f"PersonTracker.confirm_hits must be >= 1, got {confirm_hits}")
        if max_coast_frames < 0:
            raise ValueError(f"PersonTracker.max_coast_frames must be >= 0, got {max_coast_frames}")
        if not gate_m > 0.0:
            raise ValueError(f"PersonTracker.gate_m must be positive, got {gate_m}")
        self.confirm_hits = confirm_hits
        self.max_coast_frames = max_coast_frames
        self.gate_m = gate_m
        self._tracks: list[_Track] = []

    def reset(self) -> None:
        self._tracks = []

    @property
    def track_count(self) -> int:
        """Tracks held, tentative ones included."""
        return len(self._tracks)

    def update(
        self, points: Sequence[tuple[float, float]], gates_m: Sequence[float] | None = None
    ) -> list[tuple[float, float]]:
        """Feed one frame's detections (x, y in the tracking frame); returns the confirmed people, oldest first."""
        gates = [self.gate_m] * len(points) if gates_m is None else list(gates_m)
        if len(gates) != len(points):
            raise ValueError(f"PersonTracker.update: {len(points)} points but {len(gates)} gates")
        pairs = []
        for ti, t in enumerate(self._tracks):
            for di, (x, y) in enumerate(points):
                d = math.hypot(x - t.x_m, y - t.y_m)
                if d <= gates[di]:
                    pairs.append((d, ti, di))
        pairs.sort()
        track_of: dict[int, int] = {}
        used: set[int] = set()
        for _, ti, di in pairs:
            if ti not in track_of and di not in used:
                track_of[ti] = di
                used.add(di)
        kept: list[_Track] = []
        for ti, t in enumerate(self._tracks):
            matched = track_of.get(ti)
            if matched is not None:
                t.x_m, t.y_m = points[matched]
                t.hits += 1
                t.misses = 0
                kept.append(t)
            elif t.hits >= self.confirm_hits and t.misses < self.max_coast_frames:
                t.misses += 1
                kept.append(t)
            # else: a tentative track missed once, or a confirmed one coasted out: dropped
        kept.extend(_Track(float(x), float(y), 1) for di, (x, y) in enumerate(points) if di not in used)
        self._tracks = kept
        return [(t.x_m, t.y_m) for t in kept if t.hits >= self.confirm_hits]


# ---------------------------------------------------------------------------------------------------- pipeline


@dataclass(frozen=True, slots=True)
class PeopleConfig:
    """How the depth camera's frames become people.

    detector: a name in `DETECTORS` ("hog": OpenCV HOG, no downloaded weights; "onnx_yolo": `model_path`).
    score_min: detector score threshold in 0..1; None: the detector's own default (HOG: logistic of SVM margin
    0.3 = 0.574, measured on vtest.avi; YOLO: 0.25, YOLOv5's default).
    max_range_m: people farther (depth along the axis) are dropped: the D435's useful range is about 10 m, where
    its RMS depth error reaches 0.36 m (`depth_noise_sigma_m`).
    confirm_hits, max_coast_frames, gate_m: `PersonTracker`; each detection's gate is gate_m plus three times
    the D435's depth noise at its range.
    """

    detector: str = "hog"
    model_path: str | None = None
    score_min: float | None = None
    iou_max: float = 0.45
    max_range_m: float = 10.0
    min_valid_px: int = 5  # depth pixels with a return needed in a box's torso
    confirm_hits: int = 2
    max_coast_frames: int = 2
    gate_m: float = 1.0
    hog_resize_width_px: int | None = 1152
    hog_win_stride_px: int = 8
    hog_padding_px: int = 8
    hog_scale: float = 1.1
    timing_window: int = 10_000  # per-frame times kept for the p50/p99 figures

    def __post_init__(self) -> None:
        if self.detector not in DETECTORS:
            raise ValueError(f"people.detector {self.detector!r} is not one of {', '.join(DETECTORS.names())}")
        if self.detector == "onnx_yolo" and not self.model_path:
            raise ValueError("people.model_path is required by the onnx_yolo detector")
        if self.score_min is not None and not 0.0 <= self.score_min < 1.0:
            raise ValueError(f"people.score_min must be in [0, 1) or None, got {self.score_min}")
        if not 0.0 < self.iou_max <= 1.0:
            raise ValueError(f"people.iou_max must be in (0, 1], got {self.iou_max}")
        if not (math.isfinite(self.max_range_m) and self.max_range_m > 0.0):
            raise ValueError(f"people.max_range_m must be a positive number of metres, got {self.max_range_m}")
        if self.min_valid_px < 1:
            raise ValueError(f"people.min_valid_px must be >= 1, got {self.min_valid_px}")
        if self.confirm_hits < 1 or self.max_coast_frames < 0:
            raise ValueError(
                f"people.confirm_hits must be >= 1 and max_coast_frames >= 0, got {self.confirm_hits}, "
                f"{self.max_coast_frames}"
            )
        if not (math.isfinite(self.gate_m) and self.gate_m > 0.0):
            raise ValueError(f"people.gate_m must be positive, got {self.gate_m}")
        if self.hog_resize_width_px is not None and self.hog_resize_width_px < 64:
            raise ValueError(f"people.hog_resize_width_px must be None or >= 64, got {self.hog_resize_width_px}")
        if self.timing_window < 1:
            raise ValueError(f"people.timing_window must be >= 1, got {self.timing_window}")


@DETECTORS.register("hog")
def _make_hog(cfg: PeopleConfig) -> PersonDetector:
    return HogDetector(
        resize_width_px=cfg.hog_resize_width_px,
        win_stride_px=cfg.hog_win_stride_px,
        padding_px=cfg.hog_padding_px,
        scale=cfg.hog_scale,
        score_min=HOG_SCORE_MIN if cfg.score_min is None else cfg.score_min,
        iou_max=cfg.iou_max,
    )


@DETECTORS.register("onnx_yolo")
def _make_onnx_yolo(cfg: PeopleConfig) -> PersonDetector:
    if cfg.model_path is None:
        raise ValueError("people.model_path is required by the onnx_yolo detector")
    return OnnxYoloDetector(
        cfg.model_path, score_min=YOLO_SCORE_MIN if cfg.score_min is None else cfg.score_min, iou_max=cfg.iou_max
    )


class PeoplePipeline:
    """`CameraFrame` -> `PersonDetections` (camera frame), with counters.

    Counters: `frames` seen, `boxes` (from the detector or the simulator), `detections` (people reported, summed
    over frames), `rejected` by reason: per frame depth_size, image_missing, image_bad, image_size,
    detector_unavailable (the frame gives None); per box box_bad, no_depth, out_of_range (the box is skipped).
    `frame_ms` holds the last `timing_window` processing times (perf_counter: a statistic, not control input).
    """

    def __init__(
        self,
        cfg: PeopleConfig | None = None,
        intrinsics: CameraIntrinsics | None = None,
        detector: PersonDetector | None = None,
    ) -> None:
        self.cfg = cfg if cfg is not None else PeopleConfig()
        self.intrinsics = intrinsics if intrinsics is not None else CameraIntrinsics()
        self._detector = detector
        self.detector_error: str | None = None
        self.tracker = PersonTracker(self.cfg.confirm_hits, self.cfg.max_coast_frames, self.cfg.gate_m)
        self._last_pose = Pose2D(0.0, 0.0, 0.0)
        self.frames = 0
        self.boxes = 0
        self.detections = 0
        self.rejected: Counter[str] = Counter()
        self.frame_ms: deque[float] = deque(maxlen=self.cfg.timing_window)

    def detector(self) -> PersonDetector:
        """The configured detector, built on first use; raises `PerceptionError` / `DetectorModelError`."""
        if self._detector is None:
            self._detector = DETECTORS.create(self.cfg.detector, self.cfg)
        return self._detector

    def warm_up(self) -> None:
        """Build the detector and run it once on a blank image: call at start-up so that a missing library or a
        bad model stops the program there with its one-line error, not by silencing the camera later."""
        h, w = self.intrinsics.shape
        self.detector().detect(np.zeros((h, w, 3), dtype=np.uint8))

    def reset(self) -> None:
        """Forget tracks and counters (a new run); the detector is kept."""
        self.tracker.reset()
        if self._detector is not None:
            self._detector.reset()
        self._last_pose = Pose2D(0.0, 0.0, 0.0)
        self.frames = self.boxes = self.detections = 0
        self.rejected.clear()
        self.frame_ms.clear()

    def latency_ms(self, q: float) -> float:
        """The q-quantile (0..1) of the per-frame processing time, ms; nan before any frame."""
        return float(np.quantile(np.asarray(self.frame_ms), q)) if self.frame_ms else math.nan

    def process(self, frame: CameraFrame, camera_pose: Pose2D | None = None) -> PersonDetections | None:
        """One frame: the confirmed people in the camera frame, or None for a rejected frame (counted).

        `camera_pose` (the camera in the local frame) lets the tracker gate in the local frame; without one the
        last pose given is reused, which on a still machine is the same and otherwise degrades to gating in the
        camera frame.
        """
        t0 = time.perf_counter()
        self.frames += 1
        try:
            return self._process(frame, camera_pose)
        finally:
            self.frame_ms.append(1000.0 * (time.perf_counter() - t0))

    def _reject(self, reason: str) -> None:
        self.rejected[reason] += 1

    def _process(self, frame: CameraFrame, camera_pose: Pose2D | None) -> PersonDetections | None:
        intr = self.intrinsics
        shape = getattr(frame.depth, "shape", None)
        if shape is None or tuple(shape) != intr.shape:
            self._reject("depth_size")
            return None
        boxes: Sequence[PixelBox]
        if frame.boxes is not None:
            boxes = frame.boxes
        else:
            image = frame.image
            if image is None:
                self._reject("image_missing")
                return None
            if not _is_bgr_image(image):
                self._reject("image_bad")
                return None
            if image.shape[:2] != intr.shape:
                self._reject("image_size")
                return None
            if self.detector_error is not None:
                self._reject("detector_unavailable")
                return None
            try:
                detector = self.detector()
            except (PerceptionError, ValueError) as err:
                self.detector_error = str(err)  # kept, not retried every frame: warm_up() raises it at start-up
                self._reject("detector_unavailable")
                return None
            boxes = detector.detect(image)
        self.boxes += len(boxes)
        points: list[tuple[float, float]] = []
        for b in boxes:
            if not (
                all(math.isfinite(c) for c in (b.u0, b.v0, b.u1, b.v1))
                and b.u1 > b.u0
                and b.v1 > b.v0
                and b.u1 > 0
                and b.v1 > 0
                and b.u0 < intr.width_px
                and b.v0 < intr.height_px
            ):
                self._reject("box_bad")
                continue
            xy = range_bearing(b, frame.depth, intr, self.cfg.min_valid_px)
            if xy is None:
                self._reject("no_depth")
                continue
            if xy[0] > self.cfg.max_range_m:
                self._reject("out_of_range")
                continue
            points.append(xy)
        pose = camera_pose if camera_pose is not None else self._last_pose
        self._last_pose = pose
        c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
        local = [(pose.x_m + c * x - s * y, pose.y_m + s * x + c * y) for x, y in points]
        gates = [self.cfg.gate_m + 3.0 * depth_noise_sigma_m(x) for x, _ in points]
        people = []
        for xl, yl in self.tracker.update(local, gates):
            dx, dy = xl - pose.x_m, yl - pose.y_m
            people.append(PersonDetection(c * dx + s * dy, -s * dx + c * dy))
        self.detections += len(people)
        return PersonDetections(frame.t_s, tuple(people))
