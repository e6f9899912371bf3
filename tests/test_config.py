import pytest

from nbvtai.config import ConfigError, EnvConfig, load_config, merge, to_dict


def test_config_defaults_are_the_papers():
    config = EnvConfig()
    assert config.camera.depth_width == 400 and config.camera.fov_deg == 90.0
    assert config.occupancy.shape == (20, 20, 20)
    assert config.occupancy.l_free == -0.01 and config.occupancy.l_occ == pytest.approx(0.2)
    assert config.episode.start_pose == (0.0, 0.0, 10.1, 90.0, 0.0)


def test_config_loads_nested_yaml(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("camera:\n  depth_width: 128\n  fov_deg: 60\noccupancy:\n  shape: [32, 32, 16]\n")
    config = load_config(path)
    assert config.camera.depth_width == 128
    assert config.camera.fov_deg == 60.0 and isinstance(config.camera.fov_deg, float)
    assert config.occupancy.shape == (32, 32, 16)
    assert config.camera.depth_height == 400  # untouched keys keep their defaults


def test_config_unknown_key_names_key_and_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("camera:\n  depth_widht: 128\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml.*'camera\.depth_widht'"):
        load_config(path)


def test_config_wrong_type_names_key_and_file(tmp_path):
    path = tmp_path / "wrong.yaml"
    path.write_text("occupancy:\n  shape: [20, 20]\ncamera:\n  depth_width: 1.5\n")
    with pytest.raises(ConfigError, match=r"wrong\.yaml.*'occupancy\.shape'"):
        load_config(path)
    path.write_text("camera:\n  depth_width: wide\n")
    with pytest.raises(ConfigError, match=r"wrong\.yaml.*'camera\.depth_width'.*integer"):
        load_config(path)
    path.write_text("action:\n  kind: gaussian\n")
    with pytest.raises(ConfigError, match=r"'action\.kind'.*continuous"):
        load_config(path)


def test_config_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="nope.yaml"):
        load_config(tmp_path / "nope.yaml")


def test_config_merge_and_round_trip():
    config = merge(EnvConfig(), {"camera": {"depth_width": 64}})
    assert config.camera.depth_width == 64
    assert merge(EnvConfig(), to_dict(config)) == config
    with pytest.raises(ConfigError, match="'camera.nope'"):
        merge(EnvConfig(), {"camera": {"nope": 1}})


def test_config_presets_load():
    from pathlib import Path

    from nbvtai.config import TrainConfig

    for preset in sorted(Path(__file__).parent.parent.joinpath("configs").glob("*.yaml")):
        kind = TrainConfig if preset.name.startswith("train") else EnvConfig
        assert isinstance(load_config(preset, kind), kind)
