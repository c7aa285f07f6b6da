"""The urban field: buildings as prisms (footprint polygon + roof height), generated or from GeoJSON.

Frame: local NED, horizontal ``(north_m, east_m)`` from the field's origin; heights in metres up.

* :func:`generate_field` is a seeded grid city: square blocks of ``block_m`` separated by streets of
  ``street_m`` (street centrelines on the lines ``north, east = k * pitch``, pitch = block + street, so the
  origin is a crossing), each block holding one building set back from the street by a random amount and of a
  random height, or left empty (a square or a park) with probability ``empty_share``.
* :func:`field_from_geojson` reads an already parsed GeoJSON FeatureCollection of ``Polygon`` /
  ``MultiPolygon`` features with a ``height_m`` property. Coordinates are either local metres
  (``units="local_m"``, GeoJSON order ``[x, y]`` = ``[east, north]``) or WGS84 (``units="wgs84"``,
  ``[lon, lat]`` degrees, projected equirectangularly about ``origin_lat_lon_deg``, by default the mean of all
  vertices: within 0.1 % for a field a few km across). Holes (inner rings) are ignored: a courtyard is taken
  as solid, which can only overstate occlusion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from companion.errors import ConfigError
from companion.study._geometry import ConvexPieces, convex_pieces

__all__ = ["DEFAULT_FIELD_CONFIG", "Building", "FieldConfig", "UrbanField", "field_from_geojson", "generate_field"]

EARTH_RADIUS_M = 6_371_008.8  # IUGG mean radius


@dataclass(frozen=True, slots=True, eq=False)
class Building:
    """One building: footprint vertices (K, 2) as (north_m, east_m) and roof height above the ground, m."""

    footprint_ne: NDArray[np.float64]
    height_m: float


@dataclass(frozen=True, slots=True, kw_only=True)
class FieldConfig:
    """The seeded grid city (see the module header)."""

    half_size_m: float = 800.0  #: buildings cover [-half_size, half_size]^2 around the origin
    block_m: float = 80.0
    street_m: float = 20.0
    setback_max_m: float = 10.0
    height_range_m: tuple[float, float] = (10.0, 60.0)
    empty_share: float = 0.15

    @property
    def pitch_m(self) -> float:
        return self.block_m + self.street_m


DEFAULT_FIELD_CONFIG = FieldConfig()


@dataclass(frozen=True, slots=True, eq=False)
class UrbanField:
    """Buildings, their convex pieces for line-of-sight tests and, for a grid city, its street pitch."""

    buildings: tuple[Building, ...]
    street_pitch_m: float | None = None
    pieces: ConvexPieces = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "pieces",
            convex_pieces([b.footprint_ne for b in self.buildings], [b.height_m for b in self.buildings]),
        )

    def inside_building(self, points_ne: NDArray[np.float64], clearance_m: float = 0.0) -> NDArray[np.bool_]:
        """Whether each point (M, 2) is strictly inside a footprint or, with ``clearance_m`` > 0, within that
        distance of a building's bounding box (a conservative test for a walker keeping clear of walls)."""
        pts = np.atleast_2d(np.asarray(points_ne, dtype=float))
        pc = self.pieces
        if len(pc) == 0:
            return np.zeros(len(pts), dtype=bool)
        b = pc.box
        near = (
            (pts[:, None, 0] > b[None, :, 0] - clearance_m)
            & (pts[:, None, 0] < b[None, :, 2] + clearance_m)
            & (pts[:, None, 1] > b[None, :, 1] - clearance_m)
            & (pts[:, None, 1] < b[None, :, 3] + clearance_m)
        )
        if clearance_m > 0:
            return np.asarray(np.any(near, axis=1), dtype=np.bool_)
        mi, pi = np.nonzero(near)
        rel = pts[mi][:, None, :] - pc.vertex[pi]
        side = np.einsum("kej,kej->ke", pc.normal[pi], rel)
        inside = np.all((side < 0) | np.all(pc.normal[pi] == 0, axis=2), axis=1)
        out = np.zeros(len(pts), dtype=bool)
        out[mi[inside]] = True
        return out


def generate_field(rng: np.random.Generator, config: FieldConfig = DEFAULT_FIELD_CONFIG) -> UrbanField:
    """A seeded grid city (see the module header)."""
    pitch = config.pitch_m
    half_street = config.street_m / 2.0
    k_max = math.floor(config.half_size_m / pitch)
    buildings: list[Building] = []
    for i in range(-k_max, k_max):
        for j in range(-k_max, k_max):
            draws = rng.random(6)
            if draws[0] < config.empty_share:
                continue
            s = config.setback_max_m * draws[1:5]
            n0, e0 = i * pitch + half_street + s[0], j * pitch + half_street + s[1]
            n1, e1 = (i + 1) * pitch - half_street - s[2], (j + 1) * pitch - half_street - s[3]
            lo, hi = config.height_range_m
            height = lo + (hi - lo) * draws[5]
            buildings.append(Building(np.array([[n0, e0], [n1, e0], [n1, e1], [n0, e1]]), float(height)))
    return UrbanField(tuple(buildings), street_pitch_m=pitch)


def _rings(geometry: Any, where: str) -> list[list[Any]]:
    if not isinstance(geometry, dict):
        raise ConfigError(f"{where}.geometry", "must be an object")
    kind = geometry.get("type")
    coords = geometry.get("coordinates")
    if kind == "Polygon" and isinstance(coords, list) and coords:
        return [coords[0]]
    if kind == "MultiPolygon" and isinstance(coords, list):
        return [poly[0] for poly in coords if isinstance(poly, list) and poly]
    raise ConfigError(f"{where}.geometry.type", f"must be Polygon or MultiPolygon with coordinates, got {kind!r}")


def field_from_geojson(
    collection: Any,
    *,
    units: Literal["local_m", "wgs84"] = "local_m",
    origin_lat_lon_deg: tuple[float, float] | None = None,
) -> UrbanField:
    """Buildings from a parsed GeoJSON FeatureCollection (see the module header).

    Raises
    ------
    ConfigError
        Naming the feature and the field (``features[3].properties.height_m``) for anything malformed.
    """
    if not isinstance(collection, dict) or collection.get("type") != "FeatureCollection":
        raise ConfigError("geojson", "must be a FeatureCollection")
    features = collection.get("features")
    if not isinstance(features, list):
        raise ConfigError("geojson.features", "must be a list")
    if units not in ("local_m", "wgs84"):
        raise ConfigError("units", f"must be local_m or wgs84, got {units!r}")
    raw: list[tuple[NDArray[np.float64], float]] = []
    for i, feat in enumerate(features):
        where = f"features[{i}]"
        if not isinstance(feat, dict):
            raise ConfigError(where, "must be a Feature object")
        props = feat.get("properties")
        h = props.get("height_m") if isinstance(props, dict) else None
        if isinstance(h, bool) or not isinstance(h, int | float) or not math.isfinite(h) or h <= 0:
            raise ConfigError(f"{where}.properties.height_m", f"must be a positive number, got {h!r}")
        for ring in _rings(feat.get("geometry"), where):
            try:
                xy = np.array(ring, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"{where}.geometry.coordinates", "must be [[x, y], ...] numbers") from None
            if xy.ndim != 2 or xy.shape[0] < 3 or xy.shape[1] < 2 or not np.all(np.isfinite(xy)):
                raise ConfigError(f"{where}.geometry.coordinates", "a ring needs at least 3 finite [x, y] positions")
            if units == "wgs84" and (np.any(np.abs(xy[:, 0]) > 180) or np.any(np.abs(xy[:, 1]) > 90)):
                raise ConfigError(f"{where}.geometry.coordinates", "WGS84 needs |lon| <= 180 and |lat| <= 90")
            raw.append((xy[:, :2], float(h)))
    if units == "wgs84" and raw:
        allv = np.concatenate([xy for xy, _ in raw])
        lat0, lon0 = origin_lat_lon_deg if origin_lat_lon_deg else (float(allv[:, 1].mean()), float(allv[:, 0].mean()))
        k = math.pi / 180.0 * EARTH_RADIUS_M
        rings = [
            (np.stack([(xy[:, 1] - lat0) * k, (xy[:, 0] - lon0) * k * math.cos(math.radians(lat0))], axis=1), h)
            for xy, h in raw
        ]
    else:
        rings = [(np.stack([xy[:, 1], xy[:, 0]], axis=1), h) for xy, h in raw]  # [east, north] -> (north, east)
    return UrbanField(tuple(Building(fp, h) for fp, h in rings))
