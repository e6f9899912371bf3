"""The paper's presets: configs/paper.yaml (env) and configs/train_paper.yaml (training, its env block based on
configs/paper.yaml) use its semantics."""

from pathlib import Path

import pytest
import yaml

from nbvtai.config import EnvConfig, TrainConfig, load_config, to_dict
from nbvtai.envs.actions import PoseSpace

CONFIGS = Path(__file__).parent.parent / "configs"


@pytest.fixture(scope="module", params=["env", "train"])
def paper_env(request) -> EnvConfig:
    if request.param == "env":
        return load_config(CONFIGS / "paper.yaml", EnvConfig)
    return load_config(CONFIGS / "train_paper.yaml", TrainConfig).env


def test_paper_presets_use_the_released_bounds_and_grid(paper_env):
    action = paper_env.action
    assert action.kind == "continuous"
    assert (action.x_m, action.y_m, action.z_m) == ((-8.0, 8.0), (-8.0, 8.0), (0.1, 10.1))
    assert (action.pitch_deg, action.yaw_deg) == ((-90.0, 90.0), (0.0, 360.0))
    assert PoseSpace(paper_env).nvec.tolist() == [81, 81, 51, 13, 12]


def test_paper_presets_teleport_and_use_the_supplement_constants(paper_env):
    assert paper_env.collision.check == "pose" and paper_env.collision.on_collision == "terminate"
    occupancy = paper_env.occupancy
    assert occupancy.occupancy_ratio == 20.0 and occupancy.l_free == -0.01
    assert occupancy.hit_log_odds == pytest.approx(0.2)
    assert occupancy.shape == (20, 20, 20) and occupancy.observation == "probability"
    assert (paper_env.camera.depth_width, paper_env.camera.depth_height) == (400, 400)
    assert paper_env.coverage.voxel_size_m == 0.1
    assert paper_env.episode.max_steps == 100 and paper_env.episode.gray_history == 5
    assert paper_env.episode.start_pose == (0.0, 0.0, 10.1, 90.0, 0.0)


def test_train_paper_takes_its_env_from_configs_paper_yaml():
    train = load_config(CONFIGS / "train_paper.yaml", TrainConfig)
    assert to_dict(train.env) == to_dict(load_config(CONFIGS / "paper.yaml", EnvConfig))
    assert yaml.safe_load((CONFIGS / "train_paper.yaml").read_text())["env"] == {"base": "paper.yaml"}  # no copy
    assert train.num_envs == 256 and train.total_timesteps == 32_768_000
    assert train.policy.pose_encoding == "distinct"
    ppo = train.ppo
    assert (ppo.n_steps, ppo.batch_size, ppo.n_epochs, ppo.learning_rate) == (128, 128, 5, 1e-4)
    assert (ppo.gamma, ppo.gae_lambda, ppo.clip_range, ppo.vf_coef) == (0.99, 0.95, 0.2, 0.8)
    assert (ppo.ent_coef, ppo.max_grad_norm, ppo.target_kl) == (0.01, 1.0, 0.05)
