from pathlib import Path

import pytest

from nbvtai.config import (
    ConfigError,
    EnvConfig,
    ScorerTrainConfig,
    TrainConfig,
    is_scorer_config,
    load_config,
    merge,
    to_dict,
)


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


def _kind(path):
    """The settings class a config file of configs/ holds."""
    if not path.name.startswith("train"):
        return EnvConfig
    return ScorerTrainConfig if is_scorer_config(path) else TrainConfig


def test_config_presets_load():
    for preset in sorted(Path(__file__).parent.parent.joinpath("configs").glob("*.yaml")):
        assert isinstance(load_config(preset, _kind(preset)), _kind(preset))


def test_config_shipped_policy_configs_load_within_range():
    from nbvtai.config import check_ranges

    shipped = sorted(Path(__file__).parent.parent.joinpath("nbvtai", "policies", "pretrained").rglob("*.yaml"))
    assert shipped
    for path in shipped:
        kind = ScorerTrainConfig if is_scorer_config(path) else TrainConfig
        assert isinstance(load_config(path, kind), kind)
    check_ranges(EnvConfig())
    check_ranges(TrainConfig())


def _range_error(tmp_path, text, kind=EnvConfig):
    path = tmp_path / "ranges.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_config(path, kind)
    return str(caught.value)


def load_config_text(tmp_path, text, kind=EnvConfig):
    path = tmp_path / "fine.yaml"
    path.write_text(text)
    return load_config(path, kind)


def test_config_sizes_must_be_at_least_one(tmp_path):
    message = _range_error(tmp_path, "camera:\n  depth_width: 0\n")
    assert message == f"{tmp_path / 'ranges.yaml'}: key 'camera.depth_width' must be at least 1, got 0"
    assert "key 'episode.max_steps' must be at least 1, got 0" in _range_error(tmp_path, "episode: {max_steps: 0}\n")


def test_config_each_number_of_a_tuple_is_checked(tmp_path):
    message = _range_error(tmp_path, "occupancy: {shape: [20, 0, 20]}\n")
    assert "key 'occupancy.shape[1]' must be at least 1, got 0" in message


def test_config_metres_must_be_positive(tmp_path):
    message = _range_error(tmp_path, "coverage: {voxel_size_m: -0.1}\n")
    assert message.endswith("key 'coverage.voxel_size_m' must be above 0.0, got -0.1")
    assert "'collision.drone_radius_m' must be above 0.0" in _range_error(tmp_path, "collision: {drone_radius_m: 0}\n")


def test_config_field_of_view_lies_strictly_between_0_and_180_degrees(tmp_path):
    assert "'camera.fov_deg' must be below 180.0, got 180.0" in _range_error(tmp_path, "camera: {fov_deg: 180}\n")
    assert "'camera.fov_deg' must be above 0.0, got 0.0" in _range_error(tmp_path, "camera: {fov_deg: 0}\n")
    assert load_config_text(tmp_path, "camera: {fov_deg: 179.5}\n").camera.fov_deg == 179.5


def test_config_far_must_exceed_near_even_when_far_is_the_default(tmp_path):
    message = _range_error(tmp_path, "camera: {near_m: 60.0}\n")
    assert "key 'camera.far_m' must be above camera.near_m (60.0), got 50.0" in message


def test_config_occupancy_thresholds_are_ordered_within_the_clamp(tmp_path):
    message = _range_error(tmp_path, "occupancy: {free_threshold: 0.6}\n")
    assert "'occupancy.free_threshold' must be at most occupancy.occupied_threshold (0.5), got 0.6" in message
    message = _range_error(tmp_path, "occupancy: {occupied_threshold: 3.5}\n")  # l_max: nothing could be occupied
    assert "'occupancy.occupied_threshold' must be below occupancy.l_max (3.5), got 3.5" in message
    assert "'occupancy.l_free' must be at most 0.0" in _range_error(tmp_path, "occupancy: {l_free: 0.01}\n")


def test_config_fractions_lie_in_zero_to_one(tmp_path):
    message = _range_error(tmp_path, "coverage: {completion_ratio: 1.5}\n")
    assert "'coverage.completion_ratio' must be at most 1.0, got 1.5" in message
    message = _range_error(tmp_path, "coverage: {completion_ratio: 0}\n")
    assert "'coverage.completion_ratio' must be above 0.0" in message
    assert load_config_text(tmp_path, "coverage: {completion_ratio: 1.0}\n").coverage.completion_ratio == 1.0


def test_config_bounds_pairs_are_lower_then_upper(tmp_path):
    message = _range_error(tmp_path, "action: {x_m: [3, -3]}\n")
    assert "key 'action.x_m' must be a (lower, upper) pair with its lower end below its upper end" in message
    assert "got (3.0, -3.0)" in message
    assert "'action.yaw_deg' must span at most 360.0" in _range_error(tmp_path, "action: {yaw_deg: [-180, 270]}\n")
    assert "'action.pitch_deg[1]' must be at most 90.0" in _range_error(tmp_path, "action: {pitch_deg: [0, 100]}\n")


def test_config_training_settings_are_checked_with_their_dotted_keys(tmp_path):
    def error(text):
        return _range_error(tmp_path, text, TrainConfig)

    assert "key 'env.camera.gray_size' must be at least 1" in error("env: {camera: {gray_size: 0}}\n")
    assert "key 'ppo.learning_rate' must be above 0.0" in error("ppo: {learning_rate: 0}\n")
    assert "key 'ppo.gamma' must be at most 1.0" in error("ppo: {gamma: 1.01}\n")
    assert "key 'ppo.batch_size' must be at least 2" in error("ppo: {batch_size: 1}\n")
    assert "key 'policy.head_layers[1]' must be at least 1" in error("policy: {head_layers: [32, 0]}\n")
    assert "key 'seed' must be at least 0, got -1" in error("seed: -1\n")
    # An optional setting that is off (None) has no range to keep.
    assert load_config_text(tmp_path, "ppo: {target_kl: null}\n", TrainConfig).ppo.target_kl is None


def test_config_overrides_are_range_checked_too():
    with pytest.raises(ConfigError, match=r"^keyword overrides: key 'camera.depth_height' must be at least 1, got 0$"):
        merge(EnvConfig(), {"camera": {"depth_height": 0}}, source="keyword overrides")


def test_config_every_number_has_a_range_but_those_without_a_plain_one():
    import dataclasses
    import typing

    unchecked = []

    def walk(cls, prefix):
        hints = typing.get_type_hints(cls, include_extras=True)
        for f in dataclasses.fields(cls):
            hint, default = hints[f.name], getattr(cls(), f.name)
            if dataclasses.is_dataclass(default):
                walk(type(default), f"{prefix}{f.name}.")
            elif not isinstance(default, bool) and isinstance(default, int | float | tuple) and hint != tuple[str, ...]:
                if not getattr(hint, "__metadata__", ()):
                    unchecked.append(prefix + f.name)

    walk(TrainConfig, "")
    # A pose mixes metres and degrees (any value can be meant); the initial log std may be any number.
    assert unchecked == ["env.episode.start_pose", "ppo.log_std_init"]


def _write_yaml(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_config_base_values_are_kept_and_the_files_keys_merge_over_them_key_by_key(tmp_path):
    _write_yaml(tmp_path / "base.yaml", "camera: {depth_width: 128, fov_deg: 60}\noccupancy: {shape: [8, 8, 8]}\n"
                "coverage: {voxel_size_m: 0.3}\n")  # fmt: skip
    child = _write_yaml(tmp_path / "child.yaml", "base: base.yaml\ncamera: {depth_width: 64}\n"
                        "episode: {max_steps: 7}\n")  # fmt: skip
    config = load_config(child)
    assert config.camera.depth_width == 64  # the file's own value over its base's
    assert config.camera.fov_deg == 60.0  # the base's value beside it in the same block
    assert config.occupancy.shape == (8, 8, 8) and config.coverage.voxel_size_m == 0.3  # blocks the file leaves out
    assert config.episode.max_steps == 7 and config.camera.depth_height == 400  # set nowhere else: the default
    # A base of a base, each path relative to the folder of the file that names it.
    grandchild = _write_yaml(tmp_path / "sub" / "grandchild.yaml", "base: ../child.yaml\ncamera: {fov_deg: 75}\n")
    config = load_config(grandchild)
    assert (config.camera.depth_width, config.camera.fov_deg, config.episode.max_steps) == (64, 75.0, 7)
    assert config.occupancy.shape == (8, 8, 8)


def test_config_a_training_files_env_block_starts_from_the_env_file_it_names(tmp_path):
    _write_yaml(tmp_path / "envs" / "env.yaml", "arch: cpu\ncamera: {depth_width: 48, gray_size: 16}\n"
                "coverage: {voxel_size_m: 0.5}\n")  # fmt: skip
    _write_yaml(tmp_path / "train_base.yaml", "num_envs: 4\nenv: {camera: {depth_width: 32, fov_deg: 70}, "
                "episode: {max_steps: 9}}\nppo: {gamma: 0.9, n_steps: 8}\n")  # fmt: skip
    train = _write_yaml(tmp_path / "train.yaml", "base: train_base.yaml\nenv:\n  base: envs/env.yaml\n"
                        "  coverage: {voxel_size_m: 0.4}\nppo: {n_steps: 16}\n")  # fmt: skip
    config = load_config(train, TrainConfig)
    # The block: env.yaml with the block's own keys over it, then merged over the training base's env.
    assert config.env.coverage.voxel_size_m == 0.4
    assert (config.env.arch, config.env.camera.gray_size) == ("cpu", 16)
    assert config.env.camera.depth_width == 48  # env.yaml sets it: over the training base's 32
    assert config.env.camera.fov_deg == 70.0 and config.env.episode.max_steps == 9  # only the training base sets them
    assert (config.num_envs, config.ppo.gamma, config.ppo.n_steps) == (4, 0.9, 16)


def test_config_a_cycle_of_base_files_is_an_error_naming_them(tmp_path):
    first = _write_yaml(tmp_path / "first.yaml", "base: second.yaml\n")
    second = _write_yaml(tmp_path / "second.yaml", "base: first.yaml\ncamera: {depth_width: 64}\n")
    with pytest.raises(ConfigError, match="cycle") as caught:
        load_config(first)
    assert f"{first} -> {second} -> {first}" in str(caught.value)
    alone = _write_yaml(tmp_path / "alone.yaml", "base: alone.yaml\n")
    with pytest.raises(ConfigError, match=f"cycle: {alone} -> {alone}$"):
        load_config(alone)
    # Through a block's base too: an env file cannot name the training file that names it.
    train = _write_yaml(tmp_path / "train.yaml", "env: {base: env.yaml}\n")
    _write_yaml(tmp_path / "env.yaml", "base: train.yaml\n")
    with pytest.raises(ConfigError, match="cycle"):
        load_config(train, TrainConfig)


def test_config_a_missing_base_file_is_named_with_the_file_and_key_that_name_it(tmp_path):
    child = _write_yaml(tmp_path / "child.yaml", "camera: {depth_width: 64}\nbase: nowhere.yaml\n")
    with pytest.raises(ConfigError) as caught:
        load_config(child)
    message = str(caught.value)
    assert message.startswith(f"{child}: key 'base': {tmp_path / 'nowhere.yaml'}: cannot read config"), message
    with pytest.raises(ConfigError, match=r"key 'base' expects the path of a config file \(EnvConfig\), got 3"):
        load_config(_write_yaml(tmp_path / "number.yaml", "base: 3\n"))


def test_config_a_bad_key_or_value_in_a_base_file_names_the_base_file(tmp_path):
    base = _write_yaml(tmp_path / "base.yaml", "camera: {depth_widht: 128}\n")
    child = _write_yaml(tmp_path / "child.yaml", "base: base.yaml\n")
    with pytest.raises(ConfigError) as caught:
        load_config(child)
    assert str(caught.value).startswith(f"{child}: key 'base': {base}: unknown key 'camera.depth_widht'")
    # The key is named as the base file writes it, also when the base fills a block of another file.
    env = _write_yaml(tmp_path / "env.yaml", "episode: {max_steps: many}\n")
    train = _write_yaml(tmp_path / "train.yaml", "env: {base: env.yaml}\n")
    with pytest.raises(ConfigError) as caught:
        load_config(train, TrainConfig)
    assert str(caught.value).startswith(f"{train}: key 'env.base': {env}: key 'episode.max_steps' expects an integer")
    # A value out of range is checked on the merged settings and names the file that set it.
    _write_yaml(tmp_path / "range.yaml", "camera: {depth_height: 0}\n")
    child = _write_yaml(tmp_path / "child.yaml", "base: range.yaml\ncamera: {depth_width: 64}\n")
    with pytest.raises(ConfigError) as caught:
        load_config(child)
    message = f"{child}: key 'camera.depth_height' must be at least 1, got 0 (set in {tmp_path / 'range.yaml'})"
    assert str(caught.value) == message
    # A rule between two keys fails at one of them, and names the file that set that one.
    _write_yaml(tmp_path / "far.yaml", "camera: {far_m: 5.0}\n")
    child = _write_yaml(tmp_path / "child.yaml", "base: far.yaml\ncamera: {near_m: 6.0}\n")
    with pytest.raises(ConfigError, match=r"'camera.far_m' must be above camera.near_m \(6.0\), got 5.0 \(set in"):
        load_config(child)


CONFIGS = Path(__file__).parent.parent / "configs"
PRETRAINED = Path(__file__).parent.parent / "nbvtai" / "policies" / "pretrained"

# A few settings of every shipped config that its comments argue for, by dotted key.
SHIPPED_SETTINGS = {
    "default.yaml": {"camera.depth_width": 400, "coverage.voxel_size_m": 0.1, "occupancy.shape": (20, 20, 20)},
    "eval_cpu.yaml": {"camera.depth_width": 200, "camera.depth_height": 200, "coverage.voxel_size_m": 0.2,
                      "collision.check": "path"},
    "eval_teleport_cpu.yaml": {"camera.depth_width": 200, "coverage.voxel_size_m": 0.2, "collision.check": "pose"},
    "eval_yaw_cpu.yaml": {"camera.depth_width": 200, "scene.offset_m": 0.0, "scene.yaw_deg": 180.0},
    "eval_offset2_cpu.yaml": {"camera.depth_width": 200, "scene.offset_m": 2.0, "scene.yaw_deg": 180.0},
    "eval_offset4_cpu.yaml": {"camera.depth_width": 200, "scene.offset_m": 4.0, "scene.yaw_deg": 180.0},
    "paper.yaml": {"action.x_m": (-8.0, 8.0), "occupancy.observation": "probability", "collision.check": "pose"},
    "train_cpu.yaml": {"num_envs": 16, "total_timesteps": 1_000_000, "checkpoint_every": 50_000,
                       "env.camera.depth_width": 200, "env.coverage.voxel_size_m": 0.2, "env.action.kind": "orbit",
                       "env.episode.max_steps": 30, "ppo.batch_size": 256, "ppo.gamma": 0.95, "ppo.ent_coef": 0.0,
                       "ppo.learning_rate": 1e-4, "ppo.log_std_init": -1.6, "imitation.teacher": None},
    "train_box_cpu.yaml": {"num_envs": 16, "checkpoint_every": 25_000, "env.camera.depth_width": 96,
                           "env.coverage.voxel_size_m": 0.3, "env.action.kind": "continuous",
                           "env.action.x_m": (-12.0, 12.0), "env.collision.check": "pose",
                           "env.occupancy.observation": "probability", "env.episode.max_steps": 30,
                           "ppo.batch_size": 256, "ppo.gamma": 0.95, "ppo.learning_rate": 3e-5,
                           "ppo.log_std_init": -2.0, "imitation.teacher": "uniform-hemisphere",
                           "imitation.dagger_rounds": 2},
    "train_scan_rl_cpu.yaml": {"num_envs": 16, "checkpoint_every": 50_000, "env.camera.depth_width": 96,
                               "env.camera.gray_size": 32, "env.camera.rgb": True, "env.coverage.voxel_size_m": 0.3,
                               "env.action.kind": "hemisphere", "env.episode.rgb_history": 6,
                               "policy.network": "scan-rl", "ppo.gamma": 0.95, "ppo.log_std_init": -1.6,
                               "imitation.teacher": None},
    "train_scorer_cpu.yaml": {"rounds": 2, "scenes_per_round": 96, "label_image_size": 64, "label_candidates": 48,
                              "explore": 0.2, "eval_split": "val", "eval_views": 30,
                              "train_sources": ("data/default:train", "data/shapes:train"),
                              "env.camera.depth_width": 200, "env.coverage.voxel_size_m": 0.2},
    "train_scorer_houses_objects_cpu.yaml": {"rounds": 2, "train_sources": ("data/default:train",)},
    "train_scorer_surface_cpu.yaml": {"rounds": 2, "train_sources": ("data/default:train",),
                                      "scorer.surface_features": True},
    "train_paper.yaml": {"num_envs": 256, "total_timesteps": 32_768_000, "checkpoint_every": 1_000_000,
                         "env.camera.depth_width": 400, "ppo.batch_size": 128, "ppo.gamma": 0.99,
                         "ppo.ent_coef": 0.01, "policy.head_layers": (256, 256, 256)},
}  # fmt: skip


def _setting(config, dotted):
    for part in dotted.split("."):
        config = getattr(config, part)
    return config


@pytest.mark.parametrize("name", sorted(SHIPPED_SETTINGS))
def test_config_shipped_configs_hold_the_settings_their_comments_give(name):
    assert sorted(p.name for p in CONFIGS.glob("*.yaml")) == sorted(SHIPPED_SETTINGS)
    config = load_config(CONFIGS / name, _kind(CONFIGS / name))
    assert {key: _setting(config, key) for key in SHIPPED_SETTINGS[name]} == SHIPPED_SETTINGS[name]


@pytest.mark.parametrize("recipe, record", [("train_cpu.yaml", "training"), ("train_box_cpu.yaml", "training_box"),
                                            ("train_scan_rl_cpu.yaml", "training_scan_rl")])  # fmt: skip
def test_config_training_presets_are_the_settings_the_shipped_policies_trained_with(recipe, record):
    # Each record is the resolved TrainConfig that `nbv train` wrote for a shipped policy; the preset that made
    # it, read through its base, holds the same settings but for the budget that training ran to.
    preset = to_dict(load_config(CONFIGS / recipe, TrainConfig))
    trained = to_dict(load_config(PRETRAINED / record / "config.yaml", TrainConfig))
    assert preset.pop("total_timesteps") >= trained.pop("total_timesteps")
    assert preset == trained


def test_config_the_scorer_preset_is_the_settings_the_shipped_scorer_trained_with():
    preset = to_dict(load_config(CONFIGS / "train_scorer_surface_cpu.yaml", ScorerTrainConfig))
    trained = to_dict(load_config(PRETRAINED / "training_view_scorer" / "config.yaml", ScorerTrainConfig))
    assert preset == trained


def _leaves(data, prefix=""):
    """Dotted key -> value of every setting a YAML mapping writes, leaving out the ``base`` keys."""
    for key, value in data.items():
        if key == "base":
            continue
        if isinstance(value, dict):
            yield from _leaves(value, f"{prefix}{key}.")
        else:
            yield prefix + key, value


@pytest.mark.parametrize("name", sorted(set(SHIPPED_SETTINGS) - {"paper.yaml"}))
def test_config_shipped_configs_write_only_what_differs_from_their_base_or_the_defaults(name):
    # configs/paper.yaml states the paper's values, defaults among them, on purpose (its comment says so).
    import yaml

    kind = _kind(CONFIGS / name)
    data = yaml.safe_load((CONFIGS / name).read_text()) or {}
    under = to_dict(load_config(CONFIGS / data["base"], kind) if "base" in data else kind())
    repeated = []
    for key, value in _leaves(data):
        inherited = under
        for part in key.split("."):
            inherited = inherited[part]
        if inherited == value:
            repeated.append(key)
    assert not repeated, f"{name} repeats what it would get anyway: {repeated}"
