"""One declaration of every configuration key (issue 17): the example file and the docs table are generated from
it, and the generated files in the repository are exactly what it says today."""

from __future__ import annotations

from pathlib import Path

import tomllib

from companion.service._config import SECTIONS, ServiceConfig, config_from_dict, example_toml, keys, markdown_table

ROOT = Path(__file__).resolve().parents[1]


def test_the_example_file_is_generated_from_the_declaration() -> None:
    assert (ROOT / "deploy" / "companion.toml").read_text(encoding="utf-8") == example_toml(), "run tools/gen_config.py"


def test_the_docs_table_is_generated_from_the_declaration() -> None:
    assert markdown_table() in (ROOT / "docs" / "service.md").read_text(encoding="utf-8"), "run tools/gen_config.py"


def test_every_field_is_a_declared_key_in_a_known_section() -> None:
    specs = keys()
    assert [a for a, _ in specs] == [f for f in ServiceConfig.__dataclass_fields__]
    for _attr, spec in specs:
        assert spec.section in SECTIONS and spec.doc


def test_the_example_file_loads_and_every_key_in_it_is_known() -> None:
    data = tomllib.loads(example_toml())
    cfg = config_from_dict(data)
    assert cfg.recording_path == "/var/lib/companion/flight-{time}.rrd"  # an example differs from the default
    n_keys = sum(len(t) for t in data.values())
    assert n_keys == len(markdown_table().splitlines()) - 2
