"""People from the depth camera: YOLO decoding through tiny ONNX graphs, range from depth, the tracker, the
pipeline's rejections, and HOG recall on hand-labelled frames of a real video."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from forestnav.core.errors import ForestnavError, UnknownPluginError
from forestnav.core.types import CameraFrame, PixelBox, Pose2D
from forestnav.perception.camera import ArrayDepth, CameraIntrinsics, depth_noise_sigma_m
from forestnav.perception.people import (
    DETECTORS,
    DetectorModelError,
    HogDetector,
    OnnxYoloDetector,
    PeopleConfig,
    PeoplePipeline,
    PerceptionError,
    PersonTracker,
    match_boxes,
    nms,
    range_bearing,
    yolo_layout,
)

ROOT = Path(__file__).resolve().parents[2]
LABELS = ROOT / "tests" / "data" / "vtest" / "labels.json"
VIDEO = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")

onnx = pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")
pytest.importorskip("cv2")


# ------------------------------------------------------------------------------------------------ ONNX models


def constant_model(path: Path, output: np.ndarray, input_shape: tuple[int, ...] = (1, 3, 320, 320)) -> Path:
    """An ONNX graph whose output is `output` whatever the image: Constant + 0 * ReduceMax(image)."""
    from onnx import TensorProto, helper, numpy_helper

    nodes = [
        helper.make_node("ReduceMax", ["images"], ["peak"], keepdims=0),
        helper.make_node("Constant", [], ["zero"], value=numpy_helper.from_array(np.zeros((), np.float32))),
        helper.make_node("Mul", ["peak", "zero"], ["nothing"]),
        helper.make_node("Constant", [], ["boxes"], value=numpy_helper.from_array(output.astype(np.float32))),
        helper.make_node("Add", ["boxes", "nothing"], ["output0"]),
    ]
    graph = helper.make_graph(
        nodes,
        "constant_yolo",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, list(input_shape))],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, list(output.shape))],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], ir_version=8)
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def v5_row(cx: float, cy: float, w: float, h: float, obj: float, classes: dict[int, float]) -> np.ndarray:
    row = np.zeros(85, np.float32)
    row[:5] = (cx, cy, w, h, obj)
    for c, s in classes.items():
        row[5 + c] = s
    return row


def as_tuples(boxes: list[PixelBox]) -> list[tuple[float, float, float, float]]:
    return [(b.u0, b.v0, b.u1, b.v1) for b in boxes]


IMAGE_640x480 = np.zeros((480, 640, 3), np.uint8)


def test_yolov5_output_gives_the_person_boxes_back_in_image_pixels(tmp_path: Path) -> None:
    rows = np.zeros((100, 85), np.float32)  # 100 anchors: more rows than the 85 features, as every export
    rows[0] = v5_row(160, 160, 50, 100, 0.9, {0: 0.9})  # person, score 0.81
    rows[1] = v5_row(164, 162, 50, 100, 0.8, {0: 0.8})  # the same person again, 0.64: NMS removes it
    rows[2] = v5_row(260, 100, 40, 80, 0.95, {0: 0.6})  # another person, 0.57
    rows[3] = v5_row(60, 200, 30, 30, 0.9, {0: 0.3, 3: 0.9})  # a motorbike: best class 3, dropped
    rows[4] = v5_row(100, 250, 30, 60, 0.2, {0: 0.5})  # a person at 0.10 < score_min 0.25
    det = OnnxYoloDetector(constant_model(tmp_path / "v5.onnx", rows[None]))
    assert det.layout == "v5"
    assert det.input_hw_px == (320, 320)
    boxes = det.detect(IMAGE_640x480)
    # 640x480 into 320x320: scale 0.5, 40 px grey above and below; image = (model - pad) / 0.5
    assert as_tuples(boxes) == [
        pytest.approx((270.0, 140.0, 370.0, 340.0)),
        pytest.approx((480.0, 40.0, 560.0, 200.0)),
    ]
    assert [b.score for b in boxes] == [pytest.approx(0.81), pytest.approx(0.57)]


def test_yolov8_output_is_read_transposed_and_without_objectness(tmp_path: Path) -> None:
    cols = np.zeros((84, 200), np.float32)  # (4 + 80 classes, 200 anchors)
    cols[:4, 0], cols[4, 0] = (100, 108, 40, 80), 0.7  # person
    cols[:4, 1], cols[4, 1] = (102, 110, 40, 80), 0.5  # duplicate, suppressed
    cols[:4, 2], cols[4, 2], cols[4 + 2, 2] = (250, 150, 60, 40), 0.4, 0.8  # a car: class 2 wins
    cols[:4, 3], cols[4, 3] = (300, 60, 20, 40), 0.3  # person near the right edge
    det = OnnxYoloDetector(constant_model(tmp_path / "v8.onnx", cols[None], (1, 3, 256, 320)))
    assert det.layout == "v8"
    boxes = det.detect(IMAGE_640x480)
    # 640x480 into 256 (h) x 320 (w): scale 0.5, 8 px grey above and below
    assert as_tuples(boxes) == [
        pytest.approx((160.0, 120.0, 240.0, 280.0)),
        pytest.approx((580.0, 64.0, 620.0, 144.0)),
    ]
    assert [b.score for b in boxes] == [pytest.approx(0.7), pytest.approx(0.3)]


def test_yolo_boxes_past_the_image_are_clipped_to_it(tmp_path: Path) -> None:
    rows = np.zeros((90, 85), np.float32)
    rows[0] = v5_row(10, 60, 40, 60, 1.0, {0: 1.0})  # reaches left of the image
    det = OnnxYoloDetector(constant_model(tmp_path / "edge.onnx", rows[None]))
    assert as_tuples(det.detect(IMAGE_640x480)) == [pytest.approx((0.0, 0.0, 60.0, 100.0))]


def test_model_with_an_output_of_unknown_shape_is_refused_at_load_naming_file_and_shape(tmp_path: Path) -> None:
    path = constant_model(tmp_path / "classifier.onnx", np.zeros((1, 7), np.float32))
    with pytest.raises(DetectorModelError) as info:
        OnnxYoloDetector(path)
    msg = str(info.value)
    assert str(path) in msg
    assert "(1, 7)" in msg
    assert "\n" not in msg
    assert isinstance(info.value, ForestnavError)


def test_model_with_a_non_image_input_is_refused(tmp_path: Path) -> None:
    path = constant_model(tmp_path / "gray.onnx", np.zeros((1, 100, 85), np.float32), (1, 1, 64, 64))
    with pytest.raises(DetectorModelError, match=r"input shape \(1, 1, 64, 64\)"):
        OnnxYoloDetector(path)


def test_a_file_that_is_not_onnx_gives_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "weights.onnx"
    path.write_text("this is not a protobuf\n" * 20)
    with pytest.raises(DetectorModelError) as info:
        OnnxYoloDetector(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: not a loadable ONNX model")
    assert "\n" not in msg
    with pytest.raises(DetectorModelError, match="no such model file"):
        OnnxYoloDetector(tmp_path / "missing.onnx")


@pytest.mark.parametrize(
    ("shape", "layout"),
    [
        ((1, 25200, 85), "v5"),
        ((1, 84, 8400), "v8"),
        ((1, 8400, 84), "v5"),  # rows of 84 features read as YOLOv5 rows with 79 classes
        ((1, 5, 8400), "v8"),  # a single-class (person-only) YOLOv8
        ((1, 7), None),
        ((2, 100, 85), None),
        ((1, 4, 8400), None),  # no class score
    ],
)
def test_the_yolo_layout_is_read_from_the_output_shape(shape: tuple[int, ...], layout: str | None) -> None:
    assert yolo_layout(shape) == layout


# ------------------------------------------------------------------------------------------------ boxes


def test_nms_keeps_the_best_of_overlapping_boxes_and_drops_a_box_inside_another() -> None:
    boxes = [(0, 0, 10, 20), (1, 1, 11, 21), (30, 0, 40, 20), (25, -10, 45, 30), (60, 0, 70, 20)]
    scores = [0.6, 0.9, 0.8, 0.7, 0.5]
    assert nms(boxes, scores, iou_max=0.45).tolist() == [1, 2, 3, 4]  # (30..40) inside (25..45): IoU 0.25
    assert nms(boxes, scores, iou_max=0.45, ios_max=0.8).tolist() == [1, 2, 4]


def test_matching_is_one_to_one_by_overlap_or_label_centre() -> None:
    labels = [(0, 0, 10, 20), (12, 0, 22, 20)]
    dets = [(-5, -5, 27, 30), (0, 0, 10, 20)]  # a loose box over both labels, and a tight one on the first
    assert sorted(match_boxes(dets, labels)) == [(0, 1), (1, 0)]
    assert match_boxes([(50, 50, 60, 60)], labels) == []


# ------------------------------------------------------------------------------------------------ range


def person_scene(
    rng: np.random.Generator, u_centre: float, range_m: float, background_m: float = 20.0
) -> tuple[ArrayDepth, PixelBox]:
    """A D435 depth image: a person silhouette (head, torso, two legs) at range_m on a far background, D435
    noise, 10 % of pixels without a return; and a detector's box with a margin of background round it."""
    cam = CameraIntrinsics()
    h, w = cam.shape
    depth = np.full((h, w), background_m, np.float32)
    depth += rng.normal(0.0, depth_noise_sigma_m(background_m), depth.shape).astype(np.float32)
    tall_px = cam.f_v_px * 1.75 / range_m
    wide_px = cam.f_u_px * 0.45 / range_m
    top = 240.0 - 0.45 * tall_px
    u0, u1 = round(u_centre - 0.5 * wide_px), round(u_centre + 0.5 * wide_px)
    head = (round(u_centre - 0.15 * wide_px), round(u_centre + 0.15 * wide_px))
    v_head, v_hip, v_feet = round(top), round(top + 0.15 * tall_px), round(top + 0.55 * tall_px)
    v_end = round(top + tall_px)
    gap = (round(u_centre - 0.05 * wide_px), round(u_centre + 0.05 * wide_px))
    person = np.zeros((h, w), bool)
    person[v_head:v_hip, head[0] : head[1]] = True
    person[v_hip:v_feet, u0:u1] = True
    person[v_feet:v_end, u0:u1] = True
    person[v_feet:v_end, gap[0] : gap[1]] = False  # background between the legs
    depth[person] = range_m + rng.normal(0.0, depth_noise_sigma_m(range_m), int(person.sum()))
    depth[rng.random(depth.shape) < 0.10] = 0.0
    margin = 0.1 * wide_px
    box = PixelBox(u0 - margin, v_head - margin, u1 + margin, v_end + margin, 0.9)
    return ArrayDepth(depth), box


def test_a_person_at_5_m_on_a_20_m_background_is_ranged_to_2_cm_with_the_right_bearing() -> None:
    rng = np.random.default_rng(7)
    cam = CameraIntrinsics()
    for u_centre in (250.0, 424.0, 700.0):
        depth, box = person_scene(rng, u_centre, 5.0)
        xy = range_bearing(box, depth, cam)
        assert xy is not None
        x_m, y_m = xy
        assert x_m == pytest.approx(5.0, abs=0.02)
        bearing = math.atan2(y_m, x_m)
        u_mid = 0.5 * (box.u0 + box.u1)
        assert bearing == pytest.approx(-math.atan((u_mid - 424.0) / cam.f_u_px), abs=1e-9)
        assert y_m == pytest.approx(-(u_centre - 424.0) / cam.f_u_px * 5.0, abs=0.02)


def test_a_box_without_depth_returns_gives_no_range() -> None:
    cam = CameraIntrinsics()
    depth = ArrayDepth(np.zeros(cam.shape, np.float32))
    assert range_bearing(PixelBox(300, 100, 360, 300), depth, cam) is None
    with pytest.raises(ValueError, match=r"\(240, 424\)"):
        range_bearing(PixelBox(0, 0, 10, 10), ArrayDepth(np.ones((240, 424), np.float32)), cam)


# ------------------------------------------------------------------------------------------------ tracker


def test_a_person_missed_for_one_or_two_frames_stays_reported() -> None:
    tracker = PersonTracker(confirm_hits=2, max_coast_frames=2)
    seen = [[(5.0, 1.0)], [(4.9, 1.0)], [], [(4.8, 1.05)], [], [], [(4.6, 1.1)]]
    reported = [tracker.update(points) for points in seen]
    assert [len(r) for r in reported] == [0, 1, 1, 1, 1, 1, 1]
    assert reported[4] == [(4.8, 1.05)]  # coasting at its last position
    assert reported[6] == [(4.6, 1.1)]


def test_a_one_frame_false_detection_is_never_reported() -> None:
    tracker = PersonTracker()
    real = (6.0, -0.5)
    frames = [[real], [real], [real, (3.0, 2.0)], [real], [real, (8.0, -3.0)], [real]]
    reported = [tracker.update(p) for p in frames]
    assert reported == [[], [real], [real], [real], [real], [real]]


def test_a_track_lost_for_longer_than_the_coasting_is_dropped_and_must_be_confirmed_again() -> None:
    tracker = PersonTracker(confirm_hits=2, max_coast_frames=2)
    frames = [[(5.0, 0.0)], [(5.0, 0.0)], [], [], [], [(5.0, 0.0)], [(5.0, 0.0)]]
    assert [len(tracker.update(p)) for p in frames] == [0, 1, 1, 1, 0, 0, 1]


def test_two_people_side_by_side_keep_their_own_tracks() -> None:
    tracker = PersonTracker(gate_m=1.0)
    frames = [[(5.0, 0.0), (5.0, 0.8)], [(5.1, 0.75), (5.05, 0.05)], [(5.2, 0.7)]]
    reported = [tracker.update(p) for p in frames]
    assert reported[1] == [(5.05, 0.05), (5.1, 0.75)]  # oldest first: the track order is kept
    assert reported[2] == [(5.05, 0.05), (5.2, 0.7)]  # the first coasts, the second follows its detection


def test_config_latency_k_hits_delays_the_first_report_by_k_minus_one_frames() -> None:
    tracker = PersonTracker(confirm_hits=3)
    assert [len(tracker.update([(4.0, 0.0)])) for _ in range(4)] == [0, 0, 1, 1]


# ------------------------------------------------------------------------------------------------ pipeline


def test_pipeline_ranges_simulator_boxes_and_confirms_on_the_second_frame() -> None:
    rng = np.random.default_rng(3)
    pipe = PeoplePipeline(PeopleConfig())
    depth, box = person_scene(rng, 600.0, 5.0)
    first = pipe.process(CameraFrame(0.0, depth, None, (box,)))
    second = pipe.process(CameraFrame(0.1, depth, None, (box,)))
    assert first is not None and first.people == ()
    assert second is not None and second.t_s == 0.1
    (person,) = second.people
    assert person.x_m == pytest.approx(5.0, abs=0.02)
    assert person.y_m == pytest.approx(-(600.0 - 424.0) / CameraIntrinsics().f_u_px * 5.0, abs=0.02)
    assert (pipe.frames, pipe.boxes, pipe.detections) == (2, 2, 1)
    assert len(pipe.frame_ms) == 2 and pipe.latency_ms(0.5) >= 0.0


def test_a_depth_image_of_the_wrong_size_is_a_counted_rejection() -> None:
    pipe = PeoplePipeline()
    frame = CameraFrame(1.0, ArrayDepth(np.ones((480, 640), np.float32)), None, (PixelBox(10, 10, 50, 100),))
    assert pipe.process(frame) is None
    assert pipe.rejected == {"depth_size": 1}
    assert pipe.frames == 1 and pipe.boxes == 0


def test_frames_without_a_usable_image_are_counted_by_reason() -> None:
    pipe = PeoplePipeline()
    depth = ArrayDepth(np.ones((480, 848), np.float32))
    assert pipe.process(CameraFrame(0.0, depth)) is None
    assert pipe.process(CameraFrame(0.1, depth, np.zeros((480, 848), np.uint8))) is None
    assert pipe.process(CameraFrame(0.2, depth, np.zeros((240, 424, 3), np.uint8))) is None
    assert pipe.rejected == {"image_missing": 1, "image_bad": 1, "image_size": 1}


def test_boxes_without_depth_beyond_range_or_malformed_are_skipped_and_counted() -> None:
    rng = np.random.default_rng(11)
    depth_far, box_far = person_scene(rng, 300.0, 12.0, background_m=30.0)
    pipe = PeoplePipeline()
    boxes = (box_far, PixelBox(0, 0, 0, 10), PixelBox(float("nan"), 0, 10, 10), PixelBox(900, 0, 950, 100))
    out = pipe.process(CameraFrame(0.0, depth_far, None, boxes))
    assert out is not None and out.people == ()
    assert pipe.rejected == {"out_of_range": 1, "box_bad": 3}
    empty = ArrayDepth(np.zeros((480, 848), np.float32))
    assert pipe.process(CameraFrame(0.1, empty, None, (PixelBox(300, 100, 360, 300),))) is not None
    assert pipe.rejected["no_depth"] == 1


def test_with_the_camera_pose_a_standing_person_is_tracked_while_the_machine_turns() -> None:
    cam = CameraIntrinsics()
    rng = np.random.default_rng(5)
    person_local = (5.0, 0.0)  # standing 5 m east of the camera, which turns left 0.5 rad per frame

    def frame_at(yaw: float) -> CameraFrame:
        # the person's bearing in the camera frame after the turn: -yaw, as a pixel column
        u = cam.c_u_px - cam.f_u_px * math.tan(-yaw)
        depth_along_axis = person_local[0] * math.cos(yaw)
        depth, box = person_scene(rng, u, depth_along_axis)
        return CameraFrame(yaw, depth, None, (box,))

    yaws = [0.0, 0.5, 0.0]
    with_pose = PeoplePipeline()
    out = [with_pose.process(frame_at(y), Pose2D(0.0, 0.0, y)) for y in yaws]
    assert [len(o.people) for o in out if o is not None] == [0, 1, 1]
    p = out[1].people[0] if out[1] is not None else None
    assert p is not None
    assert p.x_m == pytest.approx(5.0 * math.cos(0.5), abs=0.03)
    assert p.y_m == pytest.approx(-5.0 * math.sin(0.5), abs=0.03)
    # without the pose the 2.4 m jump in the camera frame is outside the gate: never confirmed
    without = PeoplePipeline()
    out = [without.process(frame_at(y)) for y in yaws]
    assert [len(o.people) for o in out if o is not None] == [0, 0, 0]


def test_detectors_are_registered_by_name_and_unknown_names_are_refused() -> None:
    assert DETECTORS.names() == ["hog", "onnx_yolo"]
    with pytest.raises(ValueError, match="hog, onnx_yolo"):
        PeopleConfig(detector="yolov9")
    with pytest.raises(UnknownPluginError, match="known: hog, onnx_yolo"):
        DETECTORS.create("yolov9", PeopleConfig())
    with pytest.raises(ValueError, match="model_path"):
        PeopleConfig(detector="onnx_yolo")
    with pytest.raises(ValueError, match="max_range_m"):
        PeopleConfig(max_range_m=0.0)


def test_a_bad_model_path_stops_warm_up_with_its_error_and_silences_the_pipeline_after(tmp_path: Path) -> None:
    pipe = PeoplePipeline(PeopleConfig(detector="onnx_yolo", model_path=str(tmp_path / "none.onnx")))
    with pytest.raises(DetectorModelError, match=r"none\.onnx: no such model file"):
        pipe.warm_up()
    depth = ArrayDepth(np.ones((480, 848), np.float32))
    frame = CameraFrame(0.0, depth, np.zeros((480, 848, 3), np.uint8))
    assert pipe.process(frame) is None and pipe.process(frame) is None
    assert pipe.rejected == {"detector_unavailable": 2}
    assert pipe.detector_error is not None and "no such model file" in pipe.detector_error


def test_without_opencv_the_hog_detector_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "cv2", None)
    with pytest.raises(PerceptionError, match=r"forestnav\[vision\]"):
        HogDetector()


# ------------------------------------------------------------------------------------------------ real video


def read_frames(indices: set[int]) -> dict[int, np.ndarray]:
    import cv2

    cap = cv2.VideoCapture(str(VIDEO))
    out: dict[int, np.ndarray] = {}
    i = 0
    while len(out) < len(indices) and cap.grab():
        if i in indices:
            out[i] = cap.retrieve()[1]
        i += 1
    cap.release()
    return out


TEST_FRAMES = (0, 160, 320, 480, 640)  # half the labelled frames, for time; the benchmark runs all ten


# CI installs opencv-doc (scripts/ci-setup.sh): there the test runs, and fails if the video is missing
@pytest.mark.skipif(not VIDEO.is_file() and not os.environ.get("CI"),
                    reason=f"{VIDEO} not installed (Debian/Ubuntu package opencv-doc)")
def test_hog_finds_at_least_80_percent_of_the_hand_labelled_people_on_real_video() -> None:
    every = {int(k): v for k, v in json.loads(LABELS.read_text())["frames"].items()}
    assert sum(len(v) for v in every.values()) == 57
    labels = {k: every[k] for k in TEST_FRAMES}
    frames = read_frames(set(labels))
    assert sorted(frames) == sorted(labels)
    det = DETECTORS.create("hog", PeopleConfig())
    matched = found = 0
    for k, image in frames.items():
        boxes = as_tuples(det.detect(image))
        matched += len(match_boxes(boxes, labels[k]))
        found += len(boxes)
    total = sum(len(v) for v in labels.values())
    assert total == 26
    # measured 23 of these 26 (0.88; all 57: 49, 0.86) with no false detection (benchmarks/person_detector.py)
    assert matched / total >= 0.80
    assert matched / found >= 0.90
