"""The area to work, read from a file: GeoJSON or KML in lat/lon, or a YAML polygon in local metres.

- **GeoJSON** (RFC 7946): a Geometry, a Feature or a FeatureCollection holding a Polygon or a
  MultiPolygon, holes allowed; coordinates are [lon, lat] degrees, converted to the local frame of
  the datum (`forestnav.geo.frames.LocalFrame`).
- **KML** (OGC KML 2.2): every `<Polygon>` with its `outerBoundaryIs` and `innerBoundaryIs` rings,
  `lon,lat[,alt]` tuples; read with `xml.etree` (expat refuses entity expansion bombs).
- **YAML** in local metres: `boundary: [[x, y], ...]`, optional `holes: [[[x, y], ...], ...]`,
  `trees: [[x, y, radius], ...]` (small obstacles left to avoidance while driving),
  `keep_out: [[[x, y], ...], ...]` (places not to work, cut out like holes), `datum: {lat, lon}`, `name`.

Several polygons in one file are refused unless `part` names the one to plan (a WorkArea is one
polygon). Every problem is an `AreaError` (a `ScenarioError`): one line naming the file, the key
path or feature index, and what is wrong; the CLI prints it and exits 2.
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from forestnav.config.documents import parse_yaml, read_text
from forestnav.config.mission import LOCAL_EXTENT_M, WorkArea, check_extent, latlon
from forestnav.core.config import check_keys, describe, expect_list, join, to_float, to_str
from forestnav.core.errors import ScenarioError
from forestnav.geo.frames import LocalFrame

Ring = tuple[tuple[float, float], ...]
AREA_YAML_KEYS = ["name", "datum", "boundary", "holes", "trees", "keep_out"]
MIN_RING_AREA_M2 = 1e-6  # a ring with less area than this is a line or a point, not a polygon


class AreaError(ScenarioError):
    """An area file (or an `area:` key) that cannot be planned: the file, the key path and the problem."""


@dataclass(frozen=True)
class Tree:
    """A small obstacle (a trunk) inside the area: left to the planner's avoidance while driving."""

    x_m: float
    y_m: float
    radius_m: float


@dataclass(frozen=True)
class AreaSpec:
    """An area as read: the work area (local metres), its trees and keep-outs, and the datum it was read with."""

    area: WorkArea
    trees: tuple[Tree, ...] = ()
    keep_out: tuple[Ring, ...] = ()
    datum: tuple[float, float] | None = None  # the datum the file gave or the lat/lon was converted with
    name: str = ""
    source: str = "<area>"


@dataclass(frozen=True)
class _RawPolygon:
    """A polygon as found in a file, before validation: rings of points and where each ring came from."""

    boundary: Ring
    holes: tuple[Ring, ...]
    path: str  # e.g. "features[1].geometry.coordinates[0]" for the polygon
    hole_paths: tuple[str, ...]


# ---------------------------------------------------------------------------------------------- loading


def load_area(
    path: str | Path, *, datum: tuple[float, float] | None = None, part: int | None = None
) -> AreaSpec:
    """Read an area file; the format from its suffix (.geojson/.json, .kml, .yaml/.yml) or, failing that, its text."""
    return parse_area(read_text(path), str(path), datum=datum, part=part)


def parse_area(
    text: str, source: str, *, datum: tuple[float, float] | None = None, part: int | None = None
) -> AreaSpec:
    fmt = _format_of(text, source)
    if fmt == "yaml":
        data = parse_yaml(text, source)
        if not isinstance(data, Mapping):
            raise AreaError(source, "", f"expected a mapping with a 'boundary' key, got {describe(data)}")
        return area_from_mapping(data, source, datum=datum)
    frame_datum = _require_datum(datum, source)
    frame = LocalFrame(*frame_datum)
    raw = _geojson_polygons(text, source, frame) if fmt == "geojson" else _kml_polygons(text, source, frame)
    chosen = _choose(raw, part, source)
    area = validate_area(chosen.boundary, chosen.holes, source, chosen.path, chosen.hole_paths)
    return AreaSpec(area=area, datum=frame_datum, name=Path(source).stem, source=source)


def load_keep_out(path: str | Path, *, datum: tuple[float, float] | None = None) -> tuple[Ring, ...]:
    """Keep-out polygons from a file: every polygon of a GeoJSON or KML file, or a YAML `keep_out:` list
    (local metres). A keep-out is not worked: it is cut out of the area like a hole."""
    source = str(path)
    text = read_text(path)
    fmt = _format_of(text, source)
    if fmt == "yaml":
        data = parse_yaml(text, source)
        if not isinstance(data, Mapping):
            raise AreaError(source, "", f"expected a mapping with a 'keep_out' key, got {describe(data)}")
        check_keys(data, ["keep_out", "datum", "name"], "", source)
        if "keep_out" not in data:
            raise AreaError(source, "keep_out", "required key is missing (a list of polygons [[x, y], ...])")
        return _rings(data["keep_out"], "keep_out", source)
    frame = LocalFrame(*_require_datum(datum, source))
    raw = _geojson_polygons(text, source, frame) if fmt == "geojson" else _kml_polygons(text, source, frame)
    out = []
    for p in raw:
        poly = validate_area(p.boundary, (), source, p.path, ())
        out.append(poly.boundary)
    return tuple(out)


def area_from_mapping(
    data: Mapping[str, Any],
    source: str,
    *,
    path: str = "",
    datum: tuple[float, float] | None = None,
    keys: Sequence[str] = tuple(AREA_YAML_KEYS),
) -> AreaSpec:
    """An area from its YAML keys (local metres): `boundary`, `holes`, `trees`, `keep_out`, `datum`, `name`.

    `keys` narrows what is accepted (a mission's `area:` holds only `boundary` and `holes`)."""
    check_keys(data, list(keys), path, source)
    if "boundary" not in data:
        raise AreaError(source, join(path, "boundary"), "required key is missing (a polygon [[x, y], ...] in metres)")
    boundary = _ring(data["boundary"], join(path, "boundary"), source)
    holes_path = join(path, "holes")
    holes = _rings(data.get("holes", []), holes_path, source)
    area = validate_area(
        boundary, holes, source, join(path, "boundary"), tuple(join(holes_path, i) for i in range(len(holes)))
    )
    trees = _trees(data.get("trees", []), join(path, "trees"), source)
    keep_out = _rings(data.get("keep_out", []), join(path, "keep_out"), source)
    for i, ring in enumerate(keep_out):
        validate_area(ring, (), source, join(join(path, "keep_out"), i), ())
    file_datum = latlon(data["datum"], join(path, "datum"), source) if "datum" in data else datum
    name = to_str(data["name"], join(path, "name"), source) if "name" in data else Path(source).stem
    return AreaSpec(area=area, trees=trees, keep_out=keep_out, datum=file_datum, name=name, source=source)


def parse_datum_arg(text: str) -> tuple[float, float]:
    """`--datum LAT,LON` as (lat, lon) degrees; ValueError with the reason otherwise."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 2:
        raise ValueError(f"expected LAT,LON in degrees, got {text!r}")
    try:
        lat, lon = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"expected LAT,LON in degrees, got {text!r}") from None
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise ValueError(f"latitude must be within [-90, 90] degrees, got {parts[0]}")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise ValueError(f"longitude must be within [-180, 180] degrees, got {parts[1]}")
    return lat, lon


# ---------------------------------------------------------------------------------------------- validation


def validate_area(
    boundary: Ring, holes: Sequence[Ring], source: str, path: str, hole_paths: Sequence[str]
) -> WorkArea:
    """The WorkArea once the boundary is a simple polygon and every hole a simple polygon inside it, apart
    from the others; AreaError naming the ring otherwise."""
    from shapely.geometry import Polygon

    outer = _simple_polygon(boundary, source, path, "boundary")
    inner: list[Any] = []
    for ring, hpath in zip(holes, hole_paths, strict=True):
        hole = _simple_polygon(ring, source, hpath, "hole")
        if not outer.intersects(hole):
            raise AreaError(source, hpath, "the hole lies outside the boundary: a hole must be inside the area")
        if not outer.contains(hole):
            share = 100.0 * hole.difference(outer).area / hole.area
            raise AreaError(
                source, hpath, f"the hole crosses the boundary ({share:.0f} % of it lies outside): move the boundary"
                " round it, or the hole inside"
            )
        for j, other in enumerate(inner):
            if hole.intersects(other):
                raise AreaError(
                    source, hpath, f"the hole overlaps or touches the hole at {hole_paths[j]}: merge them into one"
                )
        inner.append(hole)
    area = Polygon(outer.exterior.coords, [h.exterior.coords for h in inner])
    if not area.is_valid:  # a hole touching the boundary at a point, which the checks above let through
        raise AreaError(source, path, f"the area with its holes is not a valid polygon: {_validity(area)}")
    holes_out = tuple(_open_ring(h.exterior.coords) for h in inner)
    return WorkArea(boundary=_open_ring(outer.exterior.coords), holes=holes_out)


def _simple_polygon(ring: Ring, source: str, path: str, what: str) -> Any:
    from shapely.geometry import Polygon

    if len(ring) < 3:
        raise AreaError(source, path, f"a {what} needs at least 3 distinct points, got {len(ring)}")
    poly = Polygon(ring)
    if not poly.is_valid:
        raise AreaError(source, path, f"the {what} is not a simple polygon: {_validity(poly)}")
    if poly.area < MIN_RING_AREA_M2:
        raise AreaError(source, path, f"the {what} has no area (its points lie on a line)")
    return poly


def _validity(poly: Any) -> str:
    """shapely's explain_validity as a sentence: 'Self-intersection[3 4]' -> 'self-intersection at (3.00, 4.00) m'."""
    from shapely.validation import explain_validity

    text = explain_validity(poly)
    m = re.match(r"(.*)\[(\S+) (\S+)\]$", text)
    if not m:
        return text
    what = m.group(1).strip().lower()
    try:
        return f"{what} at ({float(m.group(2)):.2f}, {float(m.group(3)):.2f}) m"
    except ValueError:
        return text


def _open_ring(coords: Any) -> Ring:
    pts = [(float(x), float(y)) for x, y, *_ in coords]
    if len(pts) > 1 and pts[0] == pts[-1]:
        pts.pop()
    return tuple(pts)


def _dedupe(points: list[tuple[float, float]]) -> Ring:
    """Drop repeated consecutive points and the closing point (GeoJSON and KML rings repeat the first)."""
    out: list[tuple[float, float]] = []
    for p in points:
        if not out or p != out[-1]:
            out.append(p)
    if len(out) > 1 and out[0] == out[-1]:
        out.pop()
    return tuple(out)


# ---------------------------------------------------------------------------------------------- YAML


def _ring(value: Any, path: str, source: str) -> Ring:
    pts = expect_list(value, path, source)
    out = []
    for i, p in enumerate(pts):
        ppath = join(path, i)
        if not isinstance(p, list | tuple) or len(p) != 2:
            raise AreaError(source, ppath, f"expected a point [x, y] in local metres, got {describe(p)}")
        x, y = to_float(p[0], join(ppath, 0), source), to_float(p[1], join(ppath, 1), source)
        out.append(check_extent(x, y, ppath, source))
    return _dedupe(out)


def _rings(value: Any, path: str, source: str) -> tuple[Ring, ...]:
    return tuple(_ring(r, join(path, i), source) for i, r in enumerate(expect_list(value, path, source)))


def _trees(value: Any, path: str, source: str) -> tuple[Tree, ...]:
    out = []
    for i, t in enumerate(expect_list(value, path, source)):
        tpath = join(path, i)
        if isinstance(t, Mapping):
            check_keys(t, ["x", "y", "radius"], tpath, source)
            for k in ("x", "y", "radius"):
                if k not in t:
                    raise AreaError(source, join(tpath, k), "required key is missing (expected {x, y, radius} m)")
            vals = [t["x"], t["y"], t["radius"]]
        elif isinstance(t, list | tuple) and len(t) == 3:
            vals = list(t)
        else:
            raise AreaError(source, tpath, f"expected a tree [x, y, radius] in metres, got {describe(t)}")
        x, y, r = (to_float(v, join(tpath, j), source) for j, v in enumerate(vals))
        check_extent(x, y, tpath, source)
        if r <= 0.0:
            raise AreaError(source, join(tpath, 2), f"a tree's radius must be > 0 m, got {r:g}")
        out.append(Tree(x, y, r))
    return tuple(out)


# ---------------------------------------------------------------------------------------------- GeoJSON


def _format_of(text: str, source: str) -> str:
    suffix = Path(source).suffix.lower()
    if suffix in (".geojson", ".json"):
        return "geojson"
    if suffix == ".kml":
        return "kml"
    if suffix in (".yaml", ".yml"):
        return "yaml"
    head = text.lstrip()[:1]
    return "geojson" if head == "{" else "kml" if head == "<" else "yaml"


def _require_datum(datum: tuple[float, float] | None, source: str) -> tuple[float, float]:
    if datum is None:
        raise AreaError(
            source, "", "the coordinates are lat/lon, and no datum was given for the local frame: give --datum"
            " LAT,LON (or a datum in the mission or scenario)"
        )
    return datum


def _geojson_polygons(text: str, source: str, frame: LocalFrame) -> list[_RawPolygon]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise AreaError(
            source, "", f"not valid GeoJSON (JSON) at line {err.lineno}, column {err.colno}: {err.msg}"
        ) from None
    except RecursionError:
        raise AreaError(source, "", "not valid GeoJSON: nested too deeply") from None
    found: list[_RawPolygon] = []
    kinds: list[str] = []
    _walk_geojson(doc, "", source, frame, found, kinds)
    if not found:
        seen = f" (found: {', '.join(sorted(set(kinds)))})" if kinds else ""
        raise AreaError(source, "", f"the GeoJSON holds no Polygon or MultiPolygon geometry{seen}")
    return found


def _walk_geojson(
    node: Any, path: str, source: str, frame: LocalFrame, found: list[_RawPolygon], kinds: list[str]
) -> None:
    if not isinstance(node, Mapping):
        raise AreaError(source, path, f"expected a GeoJSON object, got {describe(node)}")
    kind = node.get("type")
    if not isinstance(kind, str):
        raise AreaError(source, join(path, "type"), "a GeoJSON object needs a 'type' string")
    kinds.append(kind)
    if kind == "FeatureCollection":
        feats = node.get("features")
        if not isinstance(feats, list):
            raise AreaError(source, join(path, "features"), "a FeatureCollection needs a 'features' list")
        for i, f in enumerate(feats):
            _walk_geojson(f, join(join(path, "features"), i), source, frame, found, kinds)
    elif kind == "Feature":
        geom = node.get("geometry")
        if geom is not None:  # a Feature may have a null geometry (RFC 7946 §3.2)
            _walk_geojson(geom, join(path, "geometry"), source, frame, found, kinds)
    elif kind == "GeometryCollection":
        geoms = node.get("geometries")
        if not isinstance(geoms, list):
            raise AreaError(source, join(path, "geometries"), "a GeometryCollection needs a 'geometries' list")
        for i, g in enumerate(geoms):
            _walk_geojson(g, join(join(path, "geometries"), i), source, frame, found, kinds)
    elif kind == "Polygon":
        found.append(_geojson_polygon(node.get("coordinates"), join(path, "coordinates"), source, frame))
    elif kind == "MultiPolygon":
        cpath = join(path, "coordinates")
        coords = node.get("coordinates")
        if not isinstance(coords, list):
            raise AreaError(source, cpath, f"expected a list of polygons, got {describe(coords)}")
        for i, c in enumerate(coords):
            found.append(_geojson_polygon(c, join(cpath, i), source, frame))


def _geojson_polygon(coords: Any, path: str, source: str, frame: LocalFrame) -> _RawPolygon:
    if not isinstance(coords, list) or not coords:
        raise AreaError(source, path, f"expected a polygon's list of rings, got {describe(coords)}")
    rings = [_lonlat_ring(r, join(path, i), source, frame) for i, r in enumerate(coords)]
    return _RawPolygon(rings[0], tuple(rings[1:]), join(path, 0), tuple(join(path, i) for i in range(1, len(rings))))


def _lonlat_ring(value: Any, path: str, source: str, frame: LocalFrame) -> Ring:
    if not isinstance(value, list):
        raise AreaError(source, path, f"expected a ring of [lon, lat] positions, got {describe(value)}")
    out = []
    for i, pos in enumerate(value):
        ppath = join(path, i)
        if not isinstance(pos, list) or len(pos) < 2:
            raise AreaError(source, ppath, f"expected a position [lon, lat], got {describe(pos)}")
        lon, lat = to_float(pos[0], join(ppath, 0), source), to_float(pos[1], join(ppath, 1), source)
        out.append(_to_local(lon, lat, ppath, source, frame))
    return _dedupe(out)


def _to_local(lon: float, lat: float, path: str, source: str, frame: LocalFrame) -> tuple[float, float]:
    if not (-180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0):
        raise AreaError(
            source, path, f"({lon:.6g}, {lat:.6g}) is not a longitude and latitude: GeoJSON and KML positions are"
            " lon, lat in degrees; give local metres in a YAML area (boundary: [[x, y], ...])"
        )
    x, y = frame.to_local(lat, lon)
    if math.hypot(x, y) > LOCAL_EXTENT_M:
        raise AreaError(
            source, path, f"lat {lat:.6f}, lon {lon:.6f} lies {math.hypot(x, y) / 1000:.0f} km from the datum"
            f" ({frame.lat0_deg:g}, {frame.lon0_deg:g}), beyond the {LOCAL_EXTENT_M / 1000:g} km a mission may span:"
            " give a datum near the area (--datum LAT,LON)"
        )
    return x, y


# ---------------------------------------------------------------------------------------------- KML


def _local_tag(el: ET.Element) -> str:
    return el.tag.rsplit("}", 1)[-1]


def _kml_polygons(text: str, source: str, frame: LocalFrame) -> list[_RawPolygon]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        line, col = err.position
        raise AreaError(source, "", f"not valid KML (XML) at line {line}, column {col + 1}") from None
    found: list[_RawPolygon] = []
    polygons = [el for el in root.iter() if _local_tag(el) == "Polygon"]
    if not polygons:
        kinds = sorted({_local_tag(el) for el in root.iter()} & {"Point", "LineString", "LinearRing", "Placemark"})
        seen = f" (found: {', '.join(kinds)})" if kinds else ""
        raise AreaError(source, "", f"the KML holds no Polygon{seen}")
    for i, poly in enumerate(polygons):
        path = f"Polygon[{i}]"
        outer = [c for c in poly if _local_tag(c) == "outerBoundaryIs"]
        if len(outer) != 1:
            raise AreaError(source, path, f"a Polygon needs one outerBoundaryIs, got {len(outer)}")
        boundary = _kml_ring(outer[0], f"{path}.outerBoundaryIs", source, frame)
        inners = [c for c in poly if _local_tag(c) == "innerBoundaryIs"]
        hole_paths = tuple(f"{path}.innerBoundaryIs[{j}]" for j in range(len(inners)))
        holes = tuple(_kml_ring(el, hp, source, frame) for el, hp in zip(inners, hole_paths, strict=True))
        found.append(_RawPolygon(boundary, holes, f"{path}.outerBoundaryIs", hole_paths))
    return found


def _kml_ring(el: ET.Element, path: str, source: str, frame: LocalFrame) -> Ring:
    coords = [c for c in el.iter() if _local_tag(c) == "coordinates"]
    if len(coords) != 1 or not (coords[0].text or "").strip():
        raise AreaError(source, path, "expected one LinearRing with its <coordinates>")
    out = []
    for i, tup in enumerate((coords[0].text or "").split()):
        parts = tup.split(",")
        try:
            lon, lat = float(parts[0]), float(parts[1])
        except (ValueError, IndexError):
            raise AreaError(source, f"{path}.coordinates[{i}]", f"expected lon,lat[,alt], got {tup!r}") from None
        if not (math.isfinite(lon) and math.isfinite(lat)):
            raise AreaError(source, f"{path}.coordinates[{i}]", f"expected finite lon,lat, got {tup!r}")
        out.append(_to_local(lon, lat, f"{path}.coordinates[{i}]", source, frame))
    return _dedupe(out)


def _choose(raw: list[_RawPolygon], part: int | None, source: str) -> _RawPolygon:
    if part is not None:
        if not 0 <= part < len(raw):
            raise AreaError(source, "", f"--part {part}: the file holds {len(raw)} polygon(s), 0..{len(raw) - 1}")
        return raw[part]
    if len(raw) == 1:
        return raw[0]
    from shapely.geometry import Polygon

    sizes = ", ".join(f"{i}: {Polygon(p.boundary).area:.0f} m2" if len(p.boundary) >= 3 else f"{i}: -"
                      for i, p in enumerate(raw[:6]))
    raise AreaError(
        source, "", f"the file holds {len(raw)} polygons ({sizes}{', ...' if len(raw) > 6 else ''}); an area is one"
        " polygon: choose it with --part N (area: {file, part} in a scenario)"
    )
