import dataclasses

import pytest
import yaml

from roughsense.config import Config, describe, load_config
from roughsense.errors import ConfigError
from roughsense.io.config_file import save_config

from .conftest import REPO


def test_paper_defaults():
    c = Config()
    assert c.grid.resolution == 0.25
    assert c.grid.window == 5.0
    assert c.grid.height_cut == 1.0
    assert c.roughness.iterations == 100
    assert c.imu.window == 100
    assert c.imu.sample_rate == 200.0
    assert c.imu.notch_bands == [[27.5, 5.0]]
    assert c.rls.forgetting == 0.995
    assert c.rls.theta0 == [1.0, 0.0]
    assert c.bag.imu_topic == "/livox/imu" and c.bag.cloud_topic == "/cloud_map"


def test_every_field_has_unit_and_doc():
    for sec in dataclasses.fields(Config):
        for f in dataclasses.fields(sec.default_factory):
            assert f.metadata.get("unit"), f"{sec.name}.{f.name} has no unit"
            assert f.metadata.get("doc"), f"{sec.name}.{f.name} has no doc"


def test_default_yaml_documents_everything_and_overrides_nothing():
    p = REPO / "configs" / "default.yaml"
    assert load_config(p) == Config()
    data = yaml.safe_load(p.read_text())
    for sec in dataclasses.fields(Config):
        names = {f.name for f in dataclasses.fields(sec.default_factory)}
        assert set(data[sec.name]) == names, f"configs/default.yaml section {sec.name} is out of date"
    assert p.read_text().strip() == describe(Config()).strip(), (
        "regenerate: roughsense config -o configs/default.yaml"
    )


def test_yaml_overrides_only_named_keys(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("grid:\n  resolution: 0.5\nrls:\n  forgetting: 0.99\n")
    c = load_config(p)
    assert c.grid.resolution == 0.5 and c.rls.forgetting == 0.99
    assert c.grid.window == 5.0 and c.roughness.iterations == 100


def test_int_accepted_for_float(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("grid:\n  window: 4\n")
    assert load_config(p).grid.window == 4.0


@pytest.mark.parametrize(
    "text,key",
    [
        ("grid:\n  resolution: -0.25\n", "grid.resolution"),
        ("grid:\n  window: 0.1\n", "grid.window"),
        ("grid:\n  bogus: 1\n", "grid.bogus"),
        ("nosuch:\n  a: 1\n", "nosuch"),
        ("roughness:\n  iterations: 0\n", "roughness.iterations"),
        ("roughness:\n  engine: gpu\n", "roughness.engine"),
        ("rls:\n  forgetting: 1.5\n", "rls.forgetting"),
        ("imu:\n  notch_bands: [[27.5, 0]]\n", "imu.notch_bands"),
        ("grid:\n  min_points: 2.5\n", "grid.min_points"),
        ("grid:\n  resolution: .nan\n", "grid.resolution"),
    ],
)
def test_impossible_values_name_the_key(tmp_path, text, key):
    p = tmp_path / "c.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(p)


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("grid: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)
    lst = tmp_path / "list.yaml"
    lst.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_config(lst)


def test_saved_config_round_trips(tmp_path):
    c = Config().replace(grid={"resolution": 0.2}, roughness={"pc_max": 0.08})
    p = save_config(c, tmp_path / "out" / "config.yaml")
    assert load_config(p) == c
