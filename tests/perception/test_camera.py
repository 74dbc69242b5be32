"""The depth camera's pinhole model, the numpy depth image and the D435 noise model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forestnav.perception.camera import ArrayDepth, CameraIntrinsics, d435_focal_px, depth_noise_sigma_m


def test_d435_defaults_give_the_focal_lengths_of_its_fields_of_view() -> None:
    cam = CameraIntrinsics()
    assert cam.shape == (480, 848)
    assert cam.f_u_px == pytest.approx(424.0 / math.tan(math.radians(43.5)), rel=1e-12)
    assert cam.f_u_px == pytest.approx(446.8, abs=0.1)
    assert cam.f_v_px == pytest.approx(433.0, abs=0.1)
    assert (cam.c_u_px, cam.c_v_px) == (424.0, 240.0)


def test_image_edges_are_at_half_the_field_of_view() -> None:
    cam = CameraIntrinsics()
    x, y, _ = cam.pixel_ray(0.0, 240.0)
    assert math.degrees(math.atan2(y, x)) == pytest.approx(43.5, abs=1e-9)  # left edge: y left positive
    x, _, z = cam.pixel_ray(424.0, 480.0)
    assert math.degrees(math.atan2(z, x)) == pytest.approx(-29.0, abs=1e-9)  # bottom edge: below the axis


def test_projecting_a_ray_point_returns_its_pixel() -> None:
    cam = CameraIntrinsics(fx_px=420.5, fy_px=419.0, cx_px=431.2, cy_px=236.7)
    for u, v in ((0.0, 0.0), (431.2, 236.7), (800.3, 12.5), (17.0, 470.9)):
        ray = cam.pixel_ray(u, v)
        depth_m = 6.5
        uu, vv = cam.project(*(depth_m * c for c in ray))
        assert (uu, vv) == (pytest.approx(u, abs=1e-9), pytest.approx(v, abs=1e-9))


def test_a_point_one_metre_left_at_five_metres_lands_left_of_centre_by_f_over_five() -> None:
    cam = CameraIntrinsics()
    u, v = cam.project(5.0, 1.0, 0.0)
    assert u == pytest.approx(424.0 - cam.f_u_px / 5.0)
    assert v == pytest.approx(240.0)


def test_explicit_focal_length_overrides_the_field_of_view() -> None:
    cam = CameraIntrinsics(fx_px=421.0)
    assert cam.f_u_px == 421.0
    assert cam.f_v_px == pytest.approx(433.0, abs=0.1)


def test_a_point_behind_the_camera_cannot_be_projected() -> None:
    with pytest.raises(ValueError, match="not in front"):
        CameraIntrinsics().project(-1.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"width_px": 0}, "width_px"),
        ({"height_px": 480.0}, "height_px"),
        ({"hfov_deg": 180.0}, "hfov_deg"),
        ({"vfov_deg": -3.0}, "vfov_deg"),
        ({"fx_px": 0.0}, "fx_px"),
        ({"cy_px": 481.0}, "cy_px"),
    ],
)
def test_invalid_intrinsics_are_refused_naming_the_field(kwargs: dict[str, float], name: str) -> None:
    with pytest.raises(ValueError, match=name):
        CameraIntrinsics(**kwargs)  # type: ignore[arg-type]


def test_uint16_millimetres_crop_to_float_metres() -> None:
    raw = np.zeros((4, 6), dtype=np.uint16)
    raw[1, 2] = 5000
    raw[2, 3] = 65535
    depth = ArrayDepth(raw, scale_m=0.001)
    assert depth.shape == (4, 6)
    patch = depth.crop(2, 1, 4, 3)
    assert patch.dtype == np.float32
    assert patch.shape == (2, 2)
    np.testing.assert_allclose(patch, [[5.0, 0.0], [0.0, 65.535]], rtol=1e-6)


def test_float_depth_reads_nan_inf_and_negative_as_no_return() -> None:
    a = np.array([[1.5, np.nan, -2.0, np.inf]], dtype=np.float32)
    patch = ArrayDepth(a).crop(0, 0, 4, 1)
    np.testing.assert_array_equal(patch, [[1.5, 0.0, 0.0, 0.0]])
    patch[0, 0] = 9.0  # a crop is the caller's copy
    assert ArrayDepth(a).crop(0, 0, 1, 1)[0, 0] == 1.5


@pytest.mark.parametrize(
    ("array", "scale", "problem"),
    [
        (np.zeros((2, 2, 3), np.uint16), 0.001, "2-D"),
        (np.zeros((2, 2), np.int32), 1.0, "dtype"),
        (np.zeros((2, 2), np.uint16), 0.0, "scale_m"),
    ],
)
def test_bad_depth_arrays_are_refused(array: np.ndarray, scale: float, problem: str) -> None:
    with pytest.raises(ValueError, match=problem):
        ArrayDepth(array, scale_m=scale)


def test_d435_depth_noise_grows_with_the_square_of_range() -> None:
    f_px = d435_focal_px()
    assert depth_noise_sigma_m(1.0) == pytest.approx(0.08 / (f_px * 0.050))
    assert depth_noise_sigma_m(1.0) == pytest.approx(0.00358, abs=1e-5)
    assert depth_noise_sigma_m(5.0) == pytest.approx(0.0895, abs=1e-4)
    assert depth_noise_sigma_m(10.0) == pytest.approx(0.358, abs=1e-3)
    assert depth_noise_sigma_m(6.0) / depth_noise_sigma_m(3.0) == pytest.approx(4.0)
    ranges = np.array([1.0, 2.0, 4.0])
    np.testing.assert_allclose(depth_noise_sigma_m(ranges), depth_noise_sigma_m(1.0) * ranges**2)
