"""The depth camera's pinhole model, a numpy-backed depth image, and the D435's depth noise.

Frames: the camera frame is x forward along the optical axis, y left, z up (the body-frame convention); image
pixels are u right, v down, continuous coordinates with pixel (i, j) covering [i, i+1) x [j, j+1), so the
centre of the image is (width/2, height/2) and a `PixelBox` centre is ((u0+u1)/2, (v0+v1)/2). Depth values are
metres along the optical axis (the RealSense "Z" convention), not ranges along the ray.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, overload

import numpy as np
import numpy.typing as npt

D435_BASELINE_M = 0.050  # stereo baseline of the D435 (Intel RealSense D400 series product datasheet)
D435_SUBPIXEL_PX = 0.08  # typical subpixel RMS of a well-textured scene (Intel, "Tuning depth cameras ...")


@dataclass(frozen=True, slots=True)
class CameraIntrinsics:
    """A pinhole camera: image size and either fields of view or explicit focal lengths / principal point.

    Defaults are a RealSense D435 at 848 x 480 with its 87 deg x 58 deg depth field of view. Any of
    fx_px, fy_px, cx_px, cy_px given overrides the value derived from the field of view (use the calibrated
    values from `rs2_intrinsics` when the device provides them).
    """

    width_px: int = 848
    height_px: int = 480
    hfov_deg: float = 87.0
    vfov_deg: float = 58.0
    fx_px: float | None = None
    fy_px: float | None = None
    cx_px: float | None = None
    cy_px: float | None = None

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise ValueError(f"CameraIntrinsics.{name} must be a positive integer, got {value!r}")
        for name in ("hfov_deg", "vfov_deg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value < 180.0):
                raise ValueError(f"CameraIntrinsics.{name} must be in (0, 180) degrees, got {value!r}")
        for name in ("fx_px", "fy_px"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"CameraIntrinsics.{name} must be a positive focal length in pixels, got {value!r}")
        for name, limit in (("cx_px", self.width_px), ("cy_px", self.height_px)):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and 0.0 <= value <= limit):
                raise ValueError(f"CameraIntrinsics.{name} must lie in the image (0..{limit} px), got {value!r}")

    @property
    def f_u_px(self) -> float:
        """Horizontal focal length: the explicit fx_px, else (width/2) / tan(hfov/2)."""
        if self.fx_px is not None:
            return self.fx_px
        return 0.5 * self.width_px / math.tan(math.radians(0.5 * self.hfov_deg))

    @property
    def f_v_px(self) -> float:
        """Vertical focal length: the explicit fy_px, else (height/2) / tan(vfov/2)."""
        if self.fy_px is not None:
            return self.fy_px
        return 0.5 * self.height_px / math.tan(math.radians(0.5 * self.vfov_deg))

    @property
    def c_u_px(self) -> float:
        return 0.5 * self.width_px if self.cx_px is None else self.cx_px

    @property
    def c_v_px(self) -> float:
        return 0.5 * self.height_px if self.cy_px is None else self.cy_px

    @property
    def shape(self) -> tuple[int, int]:
        """(height_px, width_px), as `DepthImage.shape` and numpy give it."""
        return (self.height_px, self.width_px)

    def pixel_ray(self, u: float, v: float) -> tuple[float, float, float]:
        """The ray through image point (u, v) in the camera frame, scaled to a unit forward component.

        Multiplying it by a depth value (metres along the optical axis) gives the 3-D point.
        """
        return (1.0, -(u - self.c_u_px) / self.f_u_px, -(v - self.c_v_px) / self.f_v_px)

    def project(self, x_fwd: float, y_left: float, z_up: float) -> tuple[float, float]:
        """Image point (u, v) of a camera-frame point; raises ValueError for a point not in front of the camera."""
        if not x_fwd > 0.0:
            raise ValueError(f"cannot project a point with x_fwd = {x_fwd!r} m: it is not in front of the camera")
        return (self.c_u_px - self.f_u_px * y_left / x_fwd, self.c_v_px - self.f_v_px * z_up / x_fwd)


class ArrayDepth:
    """A `DepthImage` over a numpy array: uint16 raw units times `scale_m` (RealSense: millimetres, 0.001),
    or float metres (scale 1). Zero, negative and non-finite values read as 0 (no return)."""

    __slots__ = ("_array", "_scale_m")

    def __init__(self, array: npt.NDArray[Any], scale_m: float = 1.0) -> None:
        a = np.asarray(array)
        if a.ndim != 2:
            raise ValueError(f"ArrayDepth needs a 2-D (height, width) array, got shape {a.shape}")
        if not (a.dtype == np.uint16 or np.issubdtype(a.dtype, np.floating)):
            raise ValueError(f"ArrayDepth needs uint16 or float depth values, got dtype {a.dtype}")
        if not (math.isfinite(scale_m) and scale_m > 0.0):
            raise ValueError(f"ArrayDepth.scale_m must be a positive number of metres per unit, got {scale_m!r}")
        self._array = a
        self._scale_m = float(scale_m)

    @property
    def shape(self) -> tuple[int, int]:
        h, w = self._array.shape
        return (int(h), int(w))

    def crop(self, u0: int, v0: int, u1: int, v1: int) -> npt.NDArray[np.float32]:
        out = self._array[v0:v1, u0:u1].astype(np.float32)  # astype copies, so the caller may write to it
        if self._scale_m != 1.0:
            out *= np.float32(self._scale_m)
        if self._array.dtype != np.uint16:
            out[~np.isfinite(out) | (out < 0.0)] = 0.0
        return out


def d435_focal_px(width_px: int = 848, hfov_deg: float = 87.0) -> float:
    """Focal length of the D435's depth imager in pixels at a given resolution: 0.5 * width / tan(HFOV/2)."""
    return 0.5 * width_px / math.tan(math.radians(0.5 * hfov_deg))


@overload
def depth_noise_sigma_m(
    range_m: float, f_px: float = ..., baseline_m: float = ..., subpixel_px: float = ...
) -> float: ...
@overload
def depth_noise_sigma_m(
    range_m: npt.NDArray[np.floating[Any]], f_px: float = ..., baseline_m: float = ..., subpixel_px: float = ...
) -> npt.NDArray[np.float64]: ...
def depth_noise_sigma_m(
    range_m: float | npt.NDArray[np.floating[Any]],
    f_px: float = d435_focal_px(),
    baseline_m: float = D435_BASELINE_M,
    subpixel_px: float = D435_SUBPIXEL_PX,
) -> float | npt.NDArray[np.float64]:
    """RMS depth error of a stereo camera at depth `range_m`: z^2 * subpixel / (f_px * baseline).

    Source: Intel, "Tuning depth cameras for best performance" (Grunnet-Jepsen et al., RealSense white paper,
    2019), eq. "Depth RMS error (mm) = distance(mm)^2 x subpixel / (focal length(pixels) x baseline(mm))",
    with the D435's 50 mm baseline (D400 datasheet) and ~0.08 px subpixel RMS. At 848 px (f = 447 px) this
    is 3.6 mm at 1 m, 9 cm at 5 m and 36 cm at 10 m.
    """
    z = np.asarray(range_m, dtype=np.float64)
    sigma = z * z * (subpixel_px / (f_px * baseline_m))
    if sigma.ndim == 0:
        return float(sigma)
    return sigma
