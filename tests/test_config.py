"""Service configuration: defaults, the shipped file, and every kind of bad value refused naming its key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from companion.errors import ConfigError
from companion.service import ServiceConfig, config_from_dict, load_config

ROOT = Path(__file__).resolve().parents[1]
COMPANION = Path(sys.executable).with_name("companion")


def test_shipped_config_loads_and_matches_defaults_where_it_should() -> None:
    cfg = load_config(ROOT / "deploy" / "companion.toml")
    assert cfg.component_id == 191
    assert cfg.setpoint_hz == 20.0 and cfg.heartbeat_hz == 1.0
    assert cfg.limits == ServiceConfig().limits
    assert cfg.allowed_gcs_ids == (255,)
    assert cfg.replan_period_s == 10.0


@pytest.mark.parametrize(
    ("doc", "key"),
    [
        ({"rates": {"setpoint_hz": 0}}, "rates.setpoint_hz"),
        ({"rates": {"setpoint_hz": 1.0}}, "rates.setpoint_hz"),
        ({"rates": {"setpoint_hz": "fast"}}, "rates.setpoint_hz"),
        ({"rates": {"speedup": -1}}, "rates.speedup"),
        ({"rates": {"sped_up": 2}}, "rates.sped_up"),
        ({"link": {"endpoint": "udp:nowhere"}}, "link.endpoint"),
        ({"link": {"endpoint": "udpout:127.0.0.1:0"}}, "link.endpoint"),
        ({"link": {"flavor": "inav"}}, "link.flavor"),
        ({"link": {"component_id": 0}}, "link.component_id"),
        ({"link": {"system_id": True}}, "link.system_id"),
        ({"gcs": {"allowed_system_ids": []}}, "gcs.allowed_system_ids"),
        ({"gcs": {"allowed_system_ids": [300]}}, "gcs.allowed_system_ids"),
        ({"failsafe": {"heartbeat_timeout_s": 0}}, "failsafe.heartbeat_timeout_s"),
        ({"failsafe": {"altitude_min_m": 100, "altitude_max_m": 50}}, "failsafe.altitude_max_m"),
        ({"limits": {"v_max_mps": 10.0}}, "limits.v_max_mps"),
        ({"limits": {"accel_body_x_mps2": [1.0, 3.0]}}, "limits.accel_body_x_mps2"),
        ({"limits": {"accel_body_y_mps2": 3.0}}, "limits.accel_body_y_mps2"),
        ({"limits": {"r_min_m": float("nan")}}, "limits.r_min_m"),
        ({"orbit": {"default_speed_mps": 50.0}}, "orbit.default_speed_mps"),
        ({"replan": {"period_s": 0.1}}, "replan.period_s"),
        ({"planning": {"workers": 0}}, "planning.workers"),
        ({"recording": {"path": 3}}, "recording.path"),
        ({"nonsense": {}}, "nonsense"),
        ({"link": []}, "link"),
    ],
)
def test_bad_values_name_their_key(doc: dict, key: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ConfigError) as err:
        config_from_dict(doc)
    assert err.value.field == key


def test_serial_endpoint_needs_a_standard_baud() -> None:
    config_from_dict({"link": {"endpoint": "/dev/ttyAMA0:921600"}})
    with pytest.raises(ConfigError, match="standard rate") as err:
        config_from_dict({"link": {"endpoint": "/dev/ttyAMA0:12345"}})
    assert err.value.field == "link.endpoint"


def test_unreadable_and_unparsable_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[rates\nsetpoint_hz = 20")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(bad)


@pytest.mark.parametrize(
    ("text", "key"),
    [("[rates]\nsetpoint_hz = -5\n", "rates.setpoint_hz"), ("[limits]\nv_min_mps = 40\n", "limits.v_max_mps")],
)
def test_companion_run_exits_2_with_one_line(tmp_path: Path, text: str, key: str) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    proc = subprocess.run([str(COMPANION), "run", "--config", str(cfg)], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert key in lines[0] and "Traceback" not in proc.stderr
