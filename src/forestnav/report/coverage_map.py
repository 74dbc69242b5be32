"""The coverage map on a figure: worked, overlap and missed cells of the target (forestnav.coverage.measure),
with the keep-outs and what was worked outside the target in paler tones. Shared by `run --out`'s
trajectory.png and the report's coverage figure."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from forestnav.coverage.measure import Coverage, CoverageMap

# RGBA 0..255; the three the map is about are strong, the two context ones pale
COLORS: dict[str, tuple[int, int, int, int]] = {
    "worked": (102, 189, 99, 200),  # in the target, one pass
    "overlap": (253, 141, 60, 220),  # in the target, two or more passes
    "missed": (215, 25, 28, 200),  # coverable, never worked
    "keep_out": (150, 150, 150, 110),  # target the tool cannot reach while keeping clear of an obstacle
    "outside": (102, 189, 99, 70),  # worked outside the target (turns, detours)
}


def coverage_image(m: CoverageMap) -> npt.NDArray[np.uint8]:
    """The map as an RGBA image (rows north, for imshow with origin="lower"): one colour per class of COLORS."""
    img = np.zeros((*m.passes.shape, 4), dtype=np.uint8)
    worked = m.passes > 0
    img[m.target & ~m.coverable] = COLORS["keep_out"]
    img[worked & ~m.target] = COLORS["outside"]
    img[worked & m.target] = COLORS["worked"]
    img[(m.passes > 1) & m.target] = COLORS["overlap"]
    img[m.coverable & ~worked] = COLORS["missed"]
    return img


def draw_coverage(ax: Any, cov: Coverage, *, legend: bool = True) -> dict[str, Any]:
    """Draw the map under the paths (zorder 0), with legend entries naming the run's figures; return them."""
    from matplotlib.patches import Rectangle
    from matplotlib.transforms import Affine2D

    m = cov.map
    # the raster's frame is the local one turned by rotation_rad (forestnav.coverage.measure.lattice_rotation_rad)
    img = coverage_image(m)
    ax.imshow(img, origin="lower", extent=m.extent, interpolation="nearest", zorder=0,
              transform=Affine2D().rotate(m.rotation_rad) + ax.transData)  # fmt: skip
    corners = m.corners()
    rows, cols = np.nonzero(img[:, :, 3])
    if rows.size:  # a transformed image does not widen the limits by itself: the drawn cells do
        c, s = np.cos(m.rotation_rad), np.sin(m.rotation_rad)
        u, v = m.origin_x_m + (cols + 0.5) * m.cell_m, m.origin_y_m + (rows + 0.5) * m.cell_m
        x, y = c * u - s * v, s * u + c * v
        ax.update_datalim([(x.min(), y.min()), (x.max(), y.max())])
    pct = "n/a" if cov.coverage_pct is None else f"{cov.coverage_pct:.1f} %"
    over = "n/a" if cov.overlap_pct is None else f"{cov.overlap_pct:.1f} %"
    labels = {
        "worked": f"worked: {cov.worked_m2:.1f} m2 of the target, {pct} of the coverable",
        "overlap": f"overlap (2+ passes): {cov.overlap_m2:.1f} m2, {over} of the worked",
        "missed": f"missed: {cov.uncovered_m2:.1f} m2",
        "keep_out": "keep-out (out of the tool's reach)",
        "outside": "worked outside the target",
    }
    if legend:
        for key, label in labels.items():
            # an empty rectangle inside the map: a legend entry that draws nothing and moves no limit
            ax.add_patch(Rectangle(tuple(corners[0]), 0.0, 0.0, fc=tuple(c / 255 for c in COLORS[key]), ec="none",
                                   label=label))  # fmt: skip
    return {"coverage_pct": cov.coverage_pct, "uncovered_m2": cov.uncovered_m2, "overlap_pct": cov.overlap_pct,
            "worked_m2": cov.worked_m2, "cell_m": m.cell_m, "labels": labels}  # fmt: skip
