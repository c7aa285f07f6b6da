"""Read a flight recording back with Rerun's own reader (``rerun.chunk.RrdReader``) into numpy arrays.

``read_recording(path)`` returns a :class:`Recording`: one :class:`EntityData` per entity path (without the
leading ``/``), its rows sorted by the vehicle clock, each column a list of per-row values as stored (component
names as in the file: ``Points3D:positions``, ``Scalars:scalars``, ``TextLog:text``, or the plain names of the
recorder's ``AnyValues`` such as ``velocity_ned_mps``). Static rows have NaN times. Vectors are local NED.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.errors import ConfigError

__all__ = ["EntityData", "Recording", "read_recording"]

_TIMELINES = ("vehicle_time", "wall_time", "log_time")
_SKIP = ("rerun.controls.RowId",)


@dataclass(slots=True)
class EntityData:
    """The rows of one entity: ``t_vehicle_s`` (vehicle clock, s), ``t_wall_s`` (Unix time, s), ``columns``."""

    path: str
    t_vehicle_s: np.ndarray
    t_wall_s: np.ndarray
    columns: dict[str, list[Any]]

    def __len__(self) -> int:
        return len(self.t_vehicle_s)

    def temporal(self) -> EntityData:
        """Only the rows that are on the vehicle clock (drops static rows)."""
        keep = np.isfinite(self.t_vehicle_s)
        idx = np.flatnonzero(keep)
        return EntityData(
            self.path,
            self.t_vehicle_s[keep],
            self.t_wall_s[keep],
            {k: [v[i] for i in idx] for k, v in self.columns.items()},
        )

    def rows_with(self, name: str) -> EntityData:
        """Only the rows where column ``name`` has a value."""
        col = self.columns.get(name, [None] * len(self))
        idx = [i for i, v in enumerate(col) if v is not None]
        return EntityData(
            self.path,
            self.t_vehicle_s[idx],
            self.t_wall_s[idx],
            {k: [v[i] for i in idx] for k, v in self.columns.items()},
        )

    def array(self, name: str) -> np.ndarray:
        """Column ``name`` over the rows that have it, as floats: a batch of one is unwrapped, so
        ``Points3D:positions`` gives shape ``(n, 3)`` and a ``Scalars`` row of k values ``(n, k)``."""
        values = [v for v in self.columns.get(name, []) if v is not None]
        if not values:
            return np.empty((0,))
        rows = [v[0] if len(v) == 1 and isinstance(v[0], list | tuple) else v for v in values]
        arr = np.array(rows, dtype=float)
        return arr[:, 0] if arr.ndim == 2 and arr.shape[1] == 1 else arr

    def last(self, name: str) -> Any:
        """The newest value of ``name`` (a batch of one unwrapped), or ``None``."""
        for v in reversed(self.columns.get(name, [])):
            if v is not None:
                return v[0] if isinstance(v, list) and len(v) == 1 else v
        return None


@dataclass(slots=True)
class Recording:
    """A whole recording: its application and recording ids, timelines, entities, whether a blueprint is
    stored with it and whether the file was finalised (``has_footer``; false when cut short or saved live)."""

    path: str
    application_id: str
    recording_id: str
    has_blueprint: bool
    has_footer: bool = True
    timelines: set[str] = field(default_factory=set)
    entities: dict[str, EntityData] = field(default_factory=dict)

    def __getitem__(self, path: str) -> EntityData:
        try:
            return self.entities[path]
        except KeyError:
            raise KeyError(f"{self.path} has no entity {path!r} (it has {sorted(self.entities)})") from None

    def __contains__(self, path: str) -> bool:
        return path in self.entities

    def plan_indices(self) -> list[int]:
        """The indices of ``world/plans/<i>``, in order."""
        return sorted(
            int(p.rsplit("/", 1)[1])
            for p in self.entities
            if p.startswith("world/plans/") and p.rsplit("/", 1)[1].isdigit()
        )


def _seconds(column: Any) -> np.ndarray:
    import pyarrow as pa

    if pa.types.is_timestamp(column.type) or pa.types.is_duration(column.type):
        ns = column.cast(pa.int64()).to_numpy(zero_copy_only=False)
        return ns.astype(float) / 1e9
    return column.to_numpy(zero_copy_only=False).astype(float)


def read_recording(path: str | os.PathLike[str]) -> Recording:
    """Read ``path`` (an ``.rrd`` written by :class:`~companion.recording.FlightRecorder`).

    Raises :class:`~companion.errors.ConfigError` (field ``recording``) when the file is missing or not a
    readable recording.
    """
    from rerun.chunk import RrdReader

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ConfigError("recording", f"{path} does not exist or is not a file")
    try:
        with warnings.catch_warnings(record=True) as caught:
            # a file saved by a live viewer, or cut short by a full disk, has no footer: still readable
            warnings.simplefilter("always")
            reader = RrdReader(path)
        has_footer = not any("no footer" in str(w.message) for w in caught)
        recordings = reader.recordings()
        if not recordings:
            raise ConfigError("recording", f"{path} holds no recording")
        store = recordings[0]
        chunks = list(reader.stream(store=store).to_chunks())
        has_blueprint = bool(reader.blueprints())
    except (RuntimeError, ValueError, OSError) as exc:
        raise ConfigError("recording", f"{path} is not a readable Rerun recording: {exc}") from None

    parts: dict[str, list[tuple[np.ndarray, np.ndarray, dict[str, list[Any]]]]] = {}
    timelines: set[str] = set()
    for chunk in chunks:
        entity = chunk.entity_path.lstrip("/")
        if entity.startswith("__"):
            continue
        batch = chunk.to_record_batch()
        n = batch.num_rows
        names = batch.schema.names
        timelines.update(t for t in chunk.timeline_names if t != "log_time")
        t_v = _seconds(batch.column("vehicle_time")) if "vehicle_time" in names else np.full(n, math.nan)
        t_w = _seconds(batch.column("wall_time")) if "wall_time" in names else np.full(n, math.nan)
        cols = {name: batch.column(name).to_pylist() for name in names if name not in _TIMELINES + _SKIP}
        parts.setdefault(entity, []).append((t_v, t_w, cols))

    entities: dict[str, EntityData] = {}
    for entity, pieces in parts.items():
        t_v = np.concatenate([p[0] for p in pieces])
        t_w = np.concatenate([p[1] for p in pieces])
        names = sorted({k for p in pieces for k in p[2]})
        cols = {k: [v for p in pieces for v in p[2].get(k, [None] * len(p[0]))] for k in names}
        # static first (NaN sorts last, so key it), then by vehicle time, then wall time; stable
        order = np.lexsort((t_w, np.nan_to_num(t_v, nan=-np.inf)))
        entities[entity] = EntityData(
            entity, t_v[order], t_w[order], {k: [v[i] for i in order] for k, v in cols.items()}
        )
    return Recording(
        path=path,
        application_id=str(store.application_id),
        recording_id=str(store.recording_id),
        has_blueprint=has_blueprint,
        has_footer=has_footer,
        timelines=timelines,
        entities=entities,
    )
