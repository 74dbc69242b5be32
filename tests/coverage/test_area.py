"""Reading an area: GeoJSON and KML in lat/lon through the datum, YAML in local metres, and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from forestnav.core.errors import ScenarioError
from forestnav.coverage.area import AreaError, load_area, load_keep_out, parse_area, parse_datum_arg
from forestnav.geo.frames import LocalFrame

DATUM = (40.2033, -8.4103)
FRAME = LocalFrame(*DATUM)


def lonlat(ring: list[tuple[float, float]]) -> list[list[float]]:
    """A local ring as a closed GeoJSON ring of [lon, lat]."""
    out = []
    for x, y in [*ring, ring[0]]:
        lat, lon = FRAME.to_wgs84(x, y)
        out.append([lon, lat])
    return out


SQUARE = [(0.0, 0.0), (20.0, 0.0), (20.0, 10.0), (0.0, 10.0)]
HOLE = [(5.0, 3.0), (5.0, 6.0), (8.0, 6.0), (8.0, 3.0)]


def geojson(geometry: dict) -> str:
    return json.dumps({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {},
                                                                  "geometry": geometry}]})  # fmt: skip


def test_a_yaml_polygon_in_metres_reads_its_holes_trees_and_keep_outs() -> None:
    text = """
name: north
boundary: [[0, 0], [20, 0], [20, 10], [0, 10], [0, 0]]
holes: [[[5, 3], [5, 6], [8, 6], [8, 3]]]
trees: [[12, 5, 0.25], {x: 15, y: 2, radius: 0.2}]
keep_out: [[[16, 7], [18, 7], [18, 9]]]
"""
    spec = parse_area(text, "a.yaml")
    assert list(spec.area.boundary) == SQUARE  # the closing point is dropped
    assert len(spec.area.holes) == 1 and spec.area.polygon().area == pytest.approx(200.0 - 9.0)
    assert [(t.x_m, t.y_m, t.radius_m) for t in spec.trees] == [(12.0, 5.0, 0.25), (15.0, 2.0, 0.2)]
    assert len(spec.keep_out) == 1 and spec.name == "north" and spec.datum is None


def test_geojson_lat_lon_comes_back_in_local_metres_within_a_millimetre() -> None:
    text = geojson({"type": "Polygon", "coordinates": [lonlat(SQUARE), lonlat(HOLE)]})
    spec = parse_area(text, "a.geojson", datum=DATUM)
    for (x, y), (ex, ey) in zip(spec.area.boundary, SQUARE, strict=True):
        assert abs(x - ex) < 1e-3 and abs(y - ey) < 1e-3
    assert spec.area.polygon().area == pytest.approx(191.0, abs=0.01)
    assert spec.datum == DATUM


def test_a_one_part_multipolygon_and_a_bare_geometry_are_read() -> None:
    multi = json.dumps({"type": "MultiPolygon", "coordinates": [[lonlat(SQUARE)]]})
    assert parse_area(multi, "m.json", datum=DATUM).area.polygon().area == pytest.approx(200.0, abs=0.01)


def test_several_polygons_need_a_part_and_the_part_picks_one() -> None:
    other = [(30.0, 0.0), (34.0, 0.0), (34.0, 4.0), (30.0, 4.0)]
    text = json.dumps({"type": "MultiPolygon", "coordinates": [[lonlat(SQUARE)], [lonlat(other)]]})
    with pytest.raises(AreaError, match=r"holds 2 polygons \(0: 200 m2, 1: 16 m2\).*--part") as err:
        parse_area(text, "m.geojson", datum=DATUM)
    assert "\n" not in str(err.value)
    assert parse_area(text, "m.geojson", datum=DATUM, part=1).area.polygon().area == pytest.approx(16.0, abs=0.01)


def test_kml_outer_and_inner_boundaries_become_the_boundary_and_a_hole() -> None:
    def coords(ring: list[tuple[float, float]]) -> str:
        return " ".join(f"{lon:.9f},{lat:.9f},0" for lon, lat in lonlat(ring))

    text = f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark><name>stand</name><Polygon>
<outerBoundaryIs><LinearRing><coordinates>{coords(SQUARE)}</coordinates></LinearRing></outerBoundaryIs>
<innerBoundaryIs><LinearRing><coordinates>{coords(HOLE)}</coordinates></LinearRing></innerBoundaryIs>
</Polygon></Placemark></Document></kml>"""
    spec = parse_area(text, "a.kml", datum=DATUM)
    assert len(spec.area.holes) == 1 and spec.area.polygon().area == pytest.approx(191.0, abs=0.01)


@pytest.mark.parametrize(
    ("text", "name", "datum", "message"),
    [
        ("boundary: [[0, 0], [10, 10], [10, 0], [0, 10]]", "a.yaml", None,
         r"a\.yaml: boundary: the boundary is not a simple polygon: self-intersection at \(5\.00, 5\.00\) m"),
        ("boundary: [[0, 0], [10, 0], [10, 10], [0, 10]]\nholes: [[[20, 20], [22, 20], [22, 22]]]", "a.yaml", None,
         r"a\.yaml: holes\[0\]: the hole lies outside the boundary"),
        ("boundary: [[0, 0], [10, 0], [10, 10], [0, 10]]\nholes: [[[8, 8], [12, 8], [12, 12]]]", "a.yaml", None,
         r"holes\[0\]: the hole crosses the boundary"),
        ("boundary: [[0, 0], [10, 0], [10, 10]]\nholes: [[[5, 1], [9, 1], [9, 5]], [[6, 1], [9, 2], [8, 4]]]",
         "a.yaml", None, r"holes\[1\]: the hole overlaps or touches the hole at holes\[0\]"),
        ("boundary: [[0, 0], [10, 0]]", "a.yaml", None, r"boundary: a boundary needs at least 3 distinct points"),
        ('{"type": "Feature", "geometry": {"type": "Point", "coordinates": [-8.41, 40.2]}}', "a.geojson", DATUM,
         r"a\.geojson: the GeoJSON holds no Polygon or MultiPolygon geometry \(found: Feature, Point\)"),
        (geojson({"type": "Polygon", "coordinates": [lonlat(SQUARE)]}), "a.geojson", None,
         r"a\.geojson: the coordinates are lat/lon, and no datum was given .*--datum LAT,LON"),
        ('{"type": "Polygon", "coordinates": [[[500000, 4450000], [500010, 4450000], [500010, 4450010]]]}',
         "a.geojson", DATUM, r"coordinates\[0\]\[0\]: \(500000, 4\.45e\+06\) is not a longitude and latitude"),
        ('{"type": "Polygon", "coordinates": [[[0, 0], [0.001, 0]', "a.geojson", DATUM,
         r"a\.geojson: not valid GeoJSON \(JSON\) at line 1, column \d+"),
        ("<kml><Document><Placemark><Point><coordinates>1,2</coordinates></Point></Placemark></Document></kml>",
         "a.kml", DATUM, r"a\.kml: the KML holds no Polygon \(found: Placemark, Point\)"),
        ("<kml><Polygon><outerBoundaryIs>", "a.kml", DATUM, r"a\.kml: not valid KML \(XML\) at line 1, column \d+"),
        ("boundary: [[0, 0], [10, 0], [10, 10]]\ntrees: [[5, 2, 0]]", "a.yaml", None,
         r"trees\[0\]\[2\]: a tree's radius must be > 0 m"),
        ("boundary: [[0, 0], [10, 0], [10, 10]]\nbounds: 1", "a.yaml", None,
         r"a\.yaml: bounds: unknown key; did you mean 'boundary'"),
    ],
)  # fmt: skip
def test_each_bad_area_is_one_line_naming_the_file_and_the_key(
    text: str, name: str, datum: tuple[float, float] | None, message: str
) -> None:
    with pytest.raises(ScenarioError, match=message) as err:  # AreaError, or the shared key check's ScenarioError
        parse_area(text, name, datum=datum)
    assert "\n" not in str(err.value)


def test_keep_out_files_give_each_polygon(tmp_path: Path) -> None:
    yaml_file = tmp_path / "k.yaml"
    yaml_file.write_text("keep_out: [[[1, 1], [3, 1], [3, 3]], [[5, 5], [6, 5], [6, 6], [5, 6]]]\n")
    assert [len(r) for r in load_keep_out(yaml_file)] == [3, 4]
    gj = tmp_path / "k.geojson"
    gj.write_text(geojson({"type": "Polygon", "coordinates": [lonlat(HOLE)]}))
    (ring,) = load_keep_out(gj, datum=DATUM)
    assert len(ring) == 4 and abs(ring[0][0] - 5.0) < 1e-3


def test_a_missing_area_file_is_named() -> None:
    with pytest.raises(ScenarioError, match=r"nope\.geojson: file not found"):
        load_area("nope.geojson", datum=DATUM)


@pytest.mark.parametrize(("text", "message"), [("40.2", "expected LAT,LON"), ("91,0", "latitude must be within"),
                                               ("40,181", "longitude must be within"), ("a,b", "expected LAT,LON")])
def test_a_bad_datum_argument_says_why(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_datum_arg(text)
    assert parse_datum_arg(" 40.2033, -8.4103 ") == DATUM
