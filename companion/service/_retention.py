"""Recording retention: which old flight recordings to delete so that they do not fill the companion's disk.

A flight writes about 8 MB to the state directory (``/var/lib/companion``); nothing removed them. ``[recording]
keep_count`` keeps the newest N recordings, ``keep_days`` keeps those younger than D days (0 = no limit for
either); a recording is deleted when *either* limit says so. Only files matching the configured path template's
pattern (``flight-{time}.rrd`` -> ``flight-*.rrd``) in its directory are considered, so nothing the operator put
beside them is ever touched, and the file about to be written is never a candidate.

:func:`select_expired` is pure (names, times and limits in, names out); :func:`prune` is the thin shell that lists
the directory and unlinks, reporting what it did and any file it could not remove (never raising).
"""

from __future__ import annotations

import fnmatch
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["PruneResult", "RecordingFile", "prune", "select_expired"]

_DAY_S = 86_400.0


@dataclass(frozen=True, slots=True)
class RecordingFile:
    name: str
    mtime_s: float  # seconds since the epoch (wall clock: file times are)
    size_bytes: int = 0


@dataclass(frozen=True, slots=True)
class PruneResult:
    deleted: tuple[str, ...]
    freed_bytes: int
    errors: tuple[str, ...]


def select_expired(
    files: Sequence[RecordingFile], *, keep_count: int | None, keep_days: float, now_s: float
) -> list[str]:
    """Names to delete: all but the ``keep_count`` newest (None = keep any number; 0 = none), and any older than
    ``keep_days`` (0 = any age). Newest first by modification time, ties broken by name so the choice repeats."""
    if (keep_count is not None and keep_count < 0) or keep_days < 0:
        raise ValueError("keep_count and keep_days must be >= 0")
    ordered = sorted(files, key=lambda f: (-f.mtime_s, f.name))
    doomed: list[str] = []
    for i, f in enumerate(ordered):
        too_many = keep_count is not None and i >= keep_count
        too_old = keep_days > 0 and now_s - f.mtime_s > keep_days * _DAY_S
        if too_many or too_old:
            doomed.append(f.name)
    return doomed


def pattern_of(template: str) -> str:
    """The glob a path template's recordings match: ``{time}`` (and any other ``{...}``) becomes ``*``."""
    out, depth = [], 0
    for ch in os.path.basename(template):
        if ch == "{":
            depth += 1
            if depth == 1:
                out.append("*")
        elif ch == "}":
            depth = max(0, depth - 1)
        elif depth == 0:
            out.append(ch)
    return "".join(out)


def prune(template: str, *, keep_count: int, keep_days: float, now_s: float, exclude: str | None = None) -> PruneResult:
    """Delete the recordings of ``template``'s directory that :func:`select_expired` names.

    ``keep_count`` and ``keep_days`` are the configuration's (0 = no limit). ``exclude`` is the recording about to
    be written: it is never deleted and counts as one of the ``keep_count`` kept.
    """
    if not template or (keep_count == 0 and keep_days == 0):
        return PruneResult((), 0, ())
    directory = Path(template).parent if os.path.dirname(template) else Path(".")
    pattern = pattern_of(template)
    if "*" not in pattern:  # a fixed file name is overwritten, never accumulated
        return PruneResult((), 0, ())
    files: list[RecordingFile] = []
    sizes: dict[str, int] = {}
    try:
        entries = list(os.scandir(directory))
    except OSError as exc:
        return PruneResult((), 0, (f"{directory}: {exc.strerror or exc}",))
    for entry in entries:
        if not entry.is_file(follow_symlinks=False) or not fnmatch.fnmatchcase(entry.name, pattern):
            continue
        if exclude is not None and os.path.abspath(entry.path) == os.path.abspath(exclude):
            continue
        st = entry.stat(follow_symlinks=False)
        files.append(RecordingFile(entry.name, st.st_mtime, st.st_size))
        sizes[entry.name] = st.st_size
    count: int | None = None
    if keep_count > 0:
        count = keep_count - 1 if exclude is not None else keep_count
    deleted, errors, freed = [], [], 0
    for name in select_expired(files, keep_count=count, keep_days=keep_days, now_s=now_s):
        try:
            (directory / name).unlink()
        except OSError as exc:
            errors.append(f"{directory / name}: {exc.strerror or exc}")
            continue
        deleted.append(name)
        freed += sizes[name]
    return PruneResult(tuple(deleted), freed, tuple(errors))
