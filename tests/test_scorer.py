"""The learned view scorer: its candidates, its ranking targets, its file, that it never reads the ground truth,
and a smoke training through ``nbv train`` whose result ``nbv eval`` evaluates."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from nbvtai.config import ScorerConfig, ScorerTrainConfig, from_dict, resolve_config
from nbvtai.data import Dataset
from nbvtai.geometry.camera import look_at_pose
from nbvtai.policies.baselines import candidate_angles, hemisphere_pose
from nbvtai.policies.scorer import FEATURES, ScorerPolicy, ViewScorer, save_scorer, scorer_candidates
from nbvtai.workflows.train_scorer import _label_subset, ranking_targets, round_scenes

SMALL_ENV = {"arch": "cpu", "camera": {"depth_width": 32, "depth_height": 32, "gray_size": 16},
             "coverage": {"voxel_size_m": 0.4}, "episode": {"max_steps": 5}}  # fmt: skip
SMALL_SCORER = {"map_shape": [12, 12, 12], "fan_size": 8, "hidden": 8, "off_centre_azimuths": 2,
                "elevations": 2, "azimuths": 4, "top_azimuths": 0}  # fmt: skip


def test_candidates_are_the_hemisphere_views_then_views_of_points_off_the_centre():
    settings = ScorerConfig()
    building = np.array([[-4.0, -3.0, 0.0], [4.0, 3.0, 6.0]])
    low, high = np.array([-15.0, -15.0, 0.5, -1.6, -math.pi]), np.array([15.0, 15.0, 15.0, 1.6, math.pi])
    poses = scorer_candidates(10.0, building, settings, low, high)
    elevation, azimuth = candidate_angles(settings.elevations, settings.azimuths, top_azimuths=settings.top_azimuths)
    hemisphere = len(elevation)
    assert len(poses) == hemisphere + 5 * 2 * 2 * settings.off_centre_azimuths == 260
    np.testing.assert_allclose(poses[:hemisphere], hemisphere_pose(10.0, elevation, azimuth), atol=1e-6)
    extra = poses[hemisphere:].astype(np.float64)
    assert np.all(extra[:, :3] >= low[:3] - 1e-5) and np.all(extra[:, :3] <= high[:3] + 1e-5)
    assert np.all(extra[:, 2] >= 1.0 - 1e-5)
    # Each block of 4 x azimuths looks at one point: the middle of the height, then half-way to each side.
    per_target = 2 * 2 * settings.off_centre_azimuths
    targets = [(0, 0, 3.0), (-2.0, 0, 2.4), (2.0, 0, 2.4), (0, -1.5, 2.4), (0, 1.5, 2.4)]
    for k, target in enumerate(targets):
        block = extra[k * per_target : (k + 1) * per_target]
        expected = look_at_pose(block[:, :3], np.broadcast_to(np.array(target), block[:, :3].shape))
        np.testing.assert_allclose(block[:, 3:], expected[:, 3:], atol=1e-5)
    # The nearer of the two distances: 0.6 of the radius from the point (where the bounds do not cut it).
    first = extra[0, :3] - np.array(targets[0])
    assert np.linalg.norm(first) == pytest.approx(6.0, abs=1e-4)


def test_ranking_targets_are_a_softmax_of_the_relative_gains_over_the_allowed_candidates():
    gains = np.array([[10, 5, 0, 20]])
    allowed = np.array([[True, True, True, False]])
    targets = ranking_targets(gains, allowed, temperature=0.5)
    # Largest allowed gain 10: logits 2, 1, 0 (the fourth is not allowed, whatever its gain).
    expected = np.exp([2.0, 1.0, 0.0]) / np.exp([2.0, 1.0, 0.0]).sum()
    np.testing.assert_allclose(targets[0, :3], expected)
    assert targets[0, 3] == 0.0


def test_labels_go_to_allowed_candidates_first():
    rng = np.random.default_rng(0)
    allowed = np.array([False, True, False, True, True, False])
    picked = _label_subset(allowed, 4, rng)
    assert sorted(picked[:3]) == [1, 3, 4] and not allowed[picked[3]]
    assert len(_label_subset(allowed, 9, rng)) == 9


def test_rounds_draw_each_training_scene_once_per_pass(nbv_dataset):
    config = from_dict(ScorerTrainConfig, {"train_sources": [f"{nbv_dataset}:train"], "scenes_per_round": 1,
                                           "eval_dataset": str(nbv_dataset)})  # fmt: skip
    drawn = [names[0] for r in range(3) for _, _, names in round_scenes(config, r)]
    assert sorted(drawn) == sorted(Dataset(nbv_dataset).scenes("train"))
    with pytest.raises(ValueError, match="DATASET:SPLIT"):
        round_scenes(from_dict(ScorerTrainConfig, {"train_sources": ["nocolon"]}), 0)


def test_a_scorer_file_gives_the_same_scores_and_refuses_other_features(tmp_path):
    import torch
    from safetensors.torch import load_file, save_file

    from nbvtai.policies.learned import load_policy

    torch.manual_seed(0)
    network = ViewScorer(hidden=8)
    settings = ScorerConfig(hidden=8)
    path = save_scorer(tmp_path / "mine.safetensors", network, settings)
    loaded, env_config = load_policy(path)
    assert isinstance(loaded, ScorerPolicy) and loaded.name == "mine" and env_config is None
    features = np.random.default_rng(0).random((3, 7, len(FEATURES)), dtype=np.float32)
    np.testing.assert_allclose(loaded.scores(features), ScorerPolicy(settings, network).scores(features), rtol=1e-6)
    assert not loaded.privileged and not loaded.stochastic
    # A file whose header lists other features is refused in one line, naming the file.
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as handle:
        header = handle.metadata()
    header["features"] = json.dumps(["unknown_share"])
    save_file(load_file(str(path)), str(tmp_path / "other.safetensors"), metadata=header)
    with pytest.raises(ValueError, match="other.safetensors: the scorer was trained on features"):
        load_policy(tmp_path / "other.safetensors")


def test_surface_features_count_the_unknown_next_to_the_seen_surface_and_travel_in_the_file(nbv_dataset, tmp_path):
    import torch

    from nbvtai.envs.registry import make_env
    from nbvtai.policies.base import PolicyEnv
    from nbvtai.policies.learned import load_policy
    from nbvtai.policies.scorer import SURFACE_FEATURES, feature_names

    settings = from_dict(ScorerConfig, {**SMALL_SCORER, "surface_features": True})
    names = feature_names(settings)
    assert names == FEATURES + SURFACE_FEATURES
    torch.manual_seed(0)
    policy = ScorerPolicy(settings, ViewScorer(len(names), hidden=8))
    config = resolve_config(from_dict(type(resolve_config()), SMALL_ENV))
    env = make_env(nbv_dataset, "train", num_envs=2, config=config)
    view = PolicyEnv(env)
    env.reset(seed=0, scene_ids=[0, 1])
    policy.reset(view, seed=0)
    features = policy.features(view)
    assert features.shape[-1] == len(names)
    plain = dict(zip(names, np.moveaxis(features, -1, 0)))
    # After the first view some surface is known: its unexplored edge is a part of the unknown voxels each sees.
    surface, unknown = policy._surface.gains(policy.candidates), policy._unknown.gains(policy.candidates)
    assert surface.max() > 0 and (surface <= unknown).all() and (surface < unknown).any()
    np.testing.assert_allclose(plain["surface_share"], surface / surface.max(axis=1, keepdims=True), rtol=1e-6)
    # The file states the features it was trained on; one of the plain twelve loads as before.
    path = save_scorer(tmp_path / "surface.safetensors", policy.network, settings)
    loaded, _ = load_policy(path)
    assert loaded.features_used == names
    np.testing.assert_allclose(loaded.scores(features), policy.scores(features), rtol=1e-6)


def _fly(env, policy, views: int) -> np.ndarray:
    from nbvtai.policies.base import PolicyEnv

    view = PolicyEnv(env)
    env.reset(seed=3, scene_ids=[0, 1])
    policy.reset(view, seed=3)
    poses = [env.poses.copy()]
    for _ in range(1, views):
        env.step(policy.act(view))
        poses.append(env.poses.copy())
    return np.stack(poses)


def test_the_scorer_flies_the_same_views_when_the_ground_truth_is_replaced(nbv_dataset):
    """The policy reads its own map and poses only: with GT points moved 100 m away (nothing is ever covered, so
    every reward and coverage ratio is 0), it flies exactly the same views."""
    import torch

    from nbvtai.envs.registry import make_env
    from nbvtai.sim.coverage import CoverageTracker

    torch.manual_seed(1)
    policy = ScorerPolicy(from_dict(ScorerConfig, SMALL_SCORER), ViewScorer(hidden=8))
    config = resolve_config(from_dict(type(resolve_config()), SMALL_ENV))
    env = make_env(nbv_dataset, "train", num_envs=2, config=config, seed=0, keep_points=True)
    flown = _fly(env, policy, 5)
    assert env.coverage.ratio().max() > 0
    moved = [env.gt_points(k) + 100.0 for k in range(len(env.scene_names))]
    env.coverage = CoverageTracker.from_config(moved, config.coverage, num_envs=env.num_envs)
    again = _fly(env, policy, 5)
    assert env.coverage.ratio().max() == 0.0
    np.testing.assert_array_equal(flown, again)


def test_nbv_train_trains_a_scorer_that_nbv_eval_evaluates(nbv_dataset, tmp_path):
    import subprocess
    import sys

    import yaml

    config = {"scorer": SMALL_SCORER, "train_sources": [f"{nbv_dataset}:train"], "eval_dataset": str(nbv_dataset),
              "eval_views": 4, "num_envs": 2, "rounds": 2, "scenes_per_round": 2, "label_image_size": 16,
              "label_candidates": 4, "epochs": 2, "env": SMALL_ENV}  # fmt: skip
    path = tmp_path / "scorer.yaml"
    path.write_text(yaml.safe_dump(config))
    # The CLI runs in its own process: its envs, maps and renderers would otherwise add their Taichi trees to this
    # test worker's, which the suite keeps under a budget (conftest's snode_tree_budget).
    def nbv(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "cli.main", *args], capture_output=True, text=True)

    result = nbv("train", "--config", str(path), "--out", str(tmp_path / "run"))
    assert result.returncode == 0, result.stderr
    log = json.loads((tmp_path / "run" / "log.json").read_text())
    assert [r["round"] for r in log["rounds"]] == [0, 1]
    assert all(r["states"] > 0 and 0 < r["val_auc"] <= 100 for r in log["rounds"])
    best = max(log["rounds"], key=lambda r: r["val_auc"])["round"]
    assert log["best_round"] == best
    assert (tmp_path / "run" / "best.safetensors").read_bytes() == (
        tmp_path / "run" / f"round_{best}.safetensors"
    ).read_bytes()
    with np.load(tmp_path / "run" / "round_0.npz", allow_pickle=False) as states:
        assert states["features"].shape[1:] == (2 * 4 + 5 * 2 * 2 * 2, len(FEATURES))
        assert states["gains"].shape[1] == 4 and states["gains"].max() > 0
    # A rerun finds both rounds complete and flies nothing.
    again = nbv("train", "--config", str(path), "--out", str(tmp_path / "run"))
    assert again.returncode == 0, again.stderr
    assert json.loads((tmp_path / "run" / "log.json").read_text()) == log
    report = tmp_path / "scorer.json"
    result = nbv("eval", "--checkpoint", str(tmp_path / "run" / "best.safetensors"), "--dataset", str(nbv_dataset),
                 "--split", "val", "--views", "4", "--out", str(report))  # fmt: skip
    assert result.returncode == 0, result.stderr
    from nbvtai.reporting.reports import read_report

    data = read_report(report)
    assert data["policy"] == "view-scorer" and len(data["episodes"]) == 2
