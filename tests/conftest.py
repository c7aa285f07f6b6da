"""Shared test fixtures. Keep tool state (Rerun analytics, MAVSDK cache) out of the user's home."""

from __future__ import annotations

import os
import tempfile

_TMP_HOME = tempfile.mkdtemp(prefix="companion-tests-")
os.environ.setdefault("XDG_CONFIG_HOME", os.path.join(_TMP_HOME, "config"))
os.environ.setdefault("XDG_CACHE_HOME", os.path.join(_TMP_HOME, "cache"))
