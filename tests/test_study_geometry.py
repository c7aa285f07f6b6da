"""Line-of-sight geometry against hand-computed cases (issue 14, item 4), and the tracking-circle scoring.

Heights are metres up; the UAV flies at 200 m and the target is on the ground unless said otherwise. For a
segment from the UAV (height 200) to the target (height 0) the height at fraction t of the way is 200 (1 - t).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.dynamics import DEFAULT_THESIS_LIMITS
from companion.errors import ConfigError
from companion.study._circle import CircleConfig, choose_circle
from companion.study._field import Building, UrbanField, field_from_geojson
from companion.study._geometry import camera_sees, convex_pieces, segments_blocked


def box(n0: float, e0: float, n1: float, e1: float) -> np.ndarray:
    return np.array([[n0, e0], [n1, e0], [n1, e1], [n0, e1]], dtype=float)


def blocked(
    uav_ne: tuple[float, float],
    target_ne: tuple[float, float],
    footprint: np.ndarray,
    height_m: float,
    uav_alt_m: float = 200.0,
) -> bool:
    pieces = convex_pieces([footprint], [height_m])
    return bool(segments_blocked(np.array(uav_ne), uav_alt_m, np.array(target_ne), 0.0, pieces)[0])


def test_building_squarely_between() -> None:
    # UAV (0, 0), target (0, 1000): the wall at east 600 is crossed at t = 0.6, height 80 m; at east 400, 120 m
    fp = box(-50, 400, 50, 600)
    assert blocked((0, 0), (0, 1000), fp, 100.0)  # 80 < 100: through the wall
    assert not blocked((0, 0), (0, 1000), fp, 70.0)  # 80 > 70 and 120 > 70: over the roof
    assert blocked((0, 0), (0, 1000), fp, 81.0) and not blocked((0, 0), (0, 1000), fp, 79.0)


def test_grazing_an_edge_or_a_corner_is_clear() -> None:
    # the segment runs along the building's side n = 0: it touches the wall, never enters
    assert not blocked((0, 0), (0, 1000), box(0, 400, 100, 600), 150.0)
    assert blocked((0, 0), (0, 1000), box(-1, 400, 99, 600), 150.0)  # 1 m inside: through it
    # the diagonal n = e touches the corner (500, 500) only; 1 m over it passes (499.5, 499.5) at 100.1 m < 150
    assert not blocked((0, 0), (1000, 1000), box(500, 400, 600, 500), 150.0)
    assert blocked((0, 0), (1000, 1000), box(499, 400, 599, 500), 150.0)


def test_target_under_the_uav() -> None:
    fld = UrbanField((Building(box(20, -50, 60, 50), 190.0), Building(box(-60, -50, -20, 50), 190.0)))
    assert not segments_blocked(np.zeros(2), 200.0, np.zeros(2), 0.0, fld.pieces)[0]
    assert camera_sees(0.0, 200.0, math.radians(1.0))  # straight down is inside any cone
    assert blocked((0, 0), (0, 0), box(-10, -10, 10, 10), 50.0)  # ... unless the target is in the building


def test_uav_inside_a_footprint_above_the_roof() -> None:
    fp = box(0, 0, 100, 100)  # roof at 50 m, UAV over its middle (50, 50) at 200 m
    # to (150, 50): the line leaves the footprint at north 100, t = 0.5, height 100 m > 50: clear
    assert not blocked((50, 50), (150, 50), fp, 50.0)
    # to (110, 50): at north 100, t = 50/60, height 33.3 m < 50: through the wall
    assert blocked((50, 50), (110, 50), fp, 50.0)
    # a UAV below the roof inside the footprint is inside the building: blocked whatever the target
    assert blocked((50, 50), (500, 50), fp, 250.0)


def test_camera_cone_half_angle() -> None:
    # 45 deg at 200 m: the footprint radius is 200 m
    assert camera_sees(199.9, 200.0, math.radians(45.0)) and not camera_sees(200.1, 200.0, math.radians(45.0))
    # 70 deg: 200 tan 70 = 549.5 m
    assert camera_sees(549.0, 200.0, math.radians(70.0)) and not camera_sees(550.0, 200.0, math.radians(70.0))


def test_non_convex_footprint_keeps_its_notch() -> None:
    # an L: the notch n in (40, 100), e in (40, 100) is open ground; its convex hull would fill it
    ell = np.array([[0, 0], [100, 0], [100, 40], [40, 40], [40, 100], [0, 100]], dtype=float)
    assert len(convex_pieces([ell], [80.0])) >= 2
    assert not blocked((70, 300), (70, 50), ell, 80.0)  # into the notch, never over the arm
    # across the arm e in [0, 40] at north 70: at east 40 the height is 200 (1 - 260/350) = 51.4 m < 80
    assert blocked((70, 300), (70, -50), ell, 80.0)


def test_many_segments_at_once_match_one_by_one() -> None:
    rng = np.random.default_rng(5)
    fps = [box(n, e, n + 40, e + 30) for n, e in rng.uniform(-300, 300, (30, 2))]
    hs = list(rng.uniform(10, 150, 30))
    pieces = convex_pieces(fps, hs)
    u = rng.uniform(-600, 600, (200, 2))
    t = rng.uniform(-300, 300, (200, 2))
    together = segments_blocked(u, 200.0, t, 0.0, pieces)
    singles = [convex_pieces([fp], [h]) for fp, h in zip(fps, hs, strict=True)]
    for k in range(0, 200, 4):  # one segment against one building at a time
        assert together[k] == any(bool(segments_blocked(u[k], 200.0, t[k], 0.0, p)[0]) for p in singles)
    alone = np.zeros(200, dtype=bool)
    for p in singles:  # every segment, one building at a time
        alone |= segments_blocked(u, 200.0, t, 0.0, p)
    assert np.array_equal(together, alone) and 0 < together.sum() < 200


def test_circle_moves_away_from_a_wall_that_hides_the_target() -> None:
    """A 150 m wall (north 60-80) just north of the target hides it from the circle's northern part: from a
    point at north n the line is at 200 * 60 / n m over the wall's south face, below 150 m once n > 80, so a
    circle round the target loses the points with 500 cos(theta) > ~100 (about 7 of 16), one centred 200 m
    south only those with -200 + 500 cos(theta) > ~100 (about 5 of 16): a centre to the south wins. The 75 deg
    cone (746 m at 200 m) keeps every candidate's points in view, so the wall alone decides."""
    fld = UrbanField((Building(box(60, -2000, 80, 2000), 150.0),))
    choice = choose_circle(
        np.random.default_rng(0),
        fld,
        np.zeros(2),
        20.0,
        config=CircleConfig(),
        limits=DEFAULT_THESIS_LIMITS,
        uav_alt_m=200.0,
        target_alt_m=0.0,
        camera_half_angle_rad=math.radians(75.0),
    )
    assert choice.radius_m == 500.0
    assert choice.centre_ne[0] < 0 and choice.score > choice.scores[0]
    assert 7 / 16 <= 1 - choice.scores[0] <= 8 / 16  # the target-centred circle loses about 7 of 16 points


def test_open_ground_circle_sees_everything_and_stays_on_the_target() -> None:
    # no buildings; target samples within 50 m of the centre; circle points 500 m out: at most 550 m away,
    # inside a 72 deg cone (200 tan 72 = 615.5 m): every pair sees, and the tie goes to the target's position
    choice = choose_circle(
        np.random.default_rng(1),
        UrbanField(()),
        np.array([10.0, -20.0]),
        50.0,
        config=CircleConfig(),
        limits=DEFAULT_THESIS_LIMITS,
        uav_alt_m=200.0,
        target_alt_m=0.0,
        camera_half_angle_rad=math.radians(72.0),
    )
    assert choice.score == 1.0 and np.array_equal(choice.centre_ne, [10.0, -20.0])


def test_geojson_local_and_wgs84() -> None:
    fc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"height_m": 30},
                "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [10, 0], [10, 20], [0, 20], [0, 0]]]},
            },
        ],
    }
    fld = field_from_geojson(fc)
    fp = fld.buildings[0].footprint_ne  # GeoJSON [x, y] = [east, north]
    assert fp[:, 0].max() == 20 and fp[:, 1].max() == 10 and fld.buildings[0].height_m == 30
    # 0.001 deg of latitude = 6371008.8 * pi / 180 * 0.001 = 111.195 m; of longitude at 60 deg, half that
    deg = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"height_m": 12.5},
                "geometry": {
                    "type": "MultiPolygon",
                    "coordinates": [[[[10.0, 60.0], [10.001, 60.0], [10.001, 60.001], [10.0, 60.001]]]],
                },
            },
        ],
    }
    fp = field_from_geojson(deg, units="wgs84", origin_lat_lon_deg=(60.0, 10.0)).buildings[0].footprint_ne
    assert fp[:, 0].max() == pytest.approx(111.195, abs=1e-3)
    assert fp[:, 1].max() == pytest.approx(111.195 / 2, abs=1e-3)


@pytest.mark.parametrize(
    ("features", "field"),
    [
        (
            [
                {
                    "type": "Feature",
                    "properties": {},
                    "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1]]]},
                }
            ],
            "features[0].properties.height_m",
        ),
        (
            [{"type": "Feature", "properties": {"height_m": 5}, "geometry": {"type": "Point", "coordinates": [0, 0]}}],
            "features[0].geometry.type",
        ),
        (
            [
                {
                    "type": "Feature",
                    "properties": {"height_m": 5},
                    "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, "x"]]]},
                }
            ],
            "features[0].geometry.coordinates",
        ),
    ],
)
def test_geojson_errors_name_the_feature(features: list[object], field: str) -> None:
    with pytest.raises(ConfigError) as exc:
        field_from_geojson({"type": "FeatureCollection", "features": features})
    assert exc.value.field == field


def test_grid_index_finds_every_blocking_building_of_a_city() -> None:
    """The grid index (cells about sqrt(P) a side) must not lose a piece: a generated city's segments, some
    from far outside the city, some along its streets and some ending inside a building, against each
    building on its own (one piece, one cell: no index to get wrong)."""
    from companion.study._field import generate_field

    fld = generate_field(np.random.default_rng(3))
    rng = np.random.default_rng(4)
    u = np.concatenate([rng.uniform(-1500, 1500, (150, 2)), np.array([[0.0, -2000.0], [-2000.0, 0.0]])])
    t = np.concatenate([rng.uniform(-900, 900, (150, 2)), np.array([[0.0, 2000.0], [2000.0, 0.0]])])
    alt = rng.uniform(20.0, 300.0, len(u))
    together = segments_blocked(u, alt, t, 0.0, fld.pieces)
    alone = np.zeros(len(u), dtype=bool)
    for b in fld.buildings:
        alone |= segments_blocked(u, alt, t, 0.0, convex_pieces([b.footprint_ne], [b.height_m]))
    assert np.array_equal(together, alone)
    assert 10 < together.sum() < len(u) - 10  # both outcomes occur
