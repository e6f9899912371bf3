"""The policy registry: planners and networks by name, their flags, and the ground truth that only privileged
planners are given."""

from __future__ import annotations

import re
import subprocess
import sys
import typing

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.config import PolicyConfig
from nbvtai.policies.base import GroundTruth, Policy, PolicyEnv, policy_inputs
from nbvtai.policies.registry import (
    PolicyEntry,
    make_planner,
    network_extractor,
    policy_entry,
    policy_names,
    register,
)

SMALL_CAMERA = dict(depth_size=32, gray_size=16, max_steps=12, voxel_size_m=0.4)


def test_every_planner_entry_builds_a_policy_with_the_entrys_name_and_flags():
    for name in policy_names("planner"):
        entry, planner = policy_entry(name), make_planner(name)
        assert isinstance(planner, Policy)
        assert (planner.name, planner.stochastic, planner.privileged) == (name, entry.stochastic, entry.privileged)
    # The supplement averages the two random baselines over seeds; the two oracles read the ground truth.
    assert [n for n in policy_names() if policy_entry(n).stochastic] == ["random", "random-hemisphere"]
    assert [n for n in policy_names() if policy_entry(n).privileged] == ["oracle-greedy", "oracle-beam"]


def test_privileged_entries_say_that_they_read_the_ground_truth():
    for name in policy_names():
        entry = policy_entry(name)
        assert ("reads the ground truth" in entry.summary) == entry.privileged, name
        if entry.kind == "planner":
            assert ("reads the ground truth" in " ".join(entry.load().__doc__.split())) == entry.privileged, name


def test_the_networks_are_the_choices_of_policy_network_and_build_their_extractors():
    from nbvtai.policies.gennbv import GenNBVExtractor
    from nbvtai.policies.scan_rl import ScanRLExtractor

    choices = typing.get_args(typing.get_type_hints(PolicyConfig)["network"])
    assert policy_names("network") == list(choices)
    gennbv, options = network_extractor(PolicyConfig(use_gray=False, embed_dim=64))
    assert gennbv is GenNBVExtractor and options["use_gray"] is False and options["embed_dim"] == 64
    scan_rl, options = network_extractor(PolicyConfig(network="scan-rl", embed_dim=64))
    assert scan_rl is ScanRLExtractor and options == {"embed_dim": 64, "precision": "float32"}


def test_unknown_names_are_one_line_errors_that_list_the_registered_ones():
    with pytest.raises(ValueError) as error:
        make_planner("greedy")
    message = str(error.value)
    assert "\n" not in message and "'greedy'" in message
    assert all(name in message for name in policy_names("planner")) and "scan-rl" not in message
    with pytest.raises(ValueError, match="unknown policy 'gennbv'"):
        make_planner("gennbv")  # a network is not a planner
    with pytest.raises(ValueError, match=r"^policy.network: unknown network 'pointnet'; choose one of gennbv, scan-rl"):
        network_extractor(PolicyConfig(network="pointnet"))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="'uniform-hemisphere': .*rings"):
        make_planner("uniform-hemisphere", rings=3)
    with pytest.raises(ValueError, match="registered already"):
        register(PolicyEntry("greedy-ig", "planner", "nbvtai.policies.baselines:RandomPlanner", "a second greedy-ig"))


def test_listing_the_policies_imports_no_policy_and_the_cli_help_names_them_all():
    heavy = ("taichi", "torch", "nbvtai.policies.baselines", "nbvtai.policies.radiance", "nbvtai.policies.gennbv")
    code = (
        "import sys; from nbvtai.policies.registry import policy_names; names = policy_names(); "
        f"loaded = [m for m in {heavy!r} if m in sys.modules]; assert not loaded, loaded; print(len(names))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert result.returncode == 0 and result.stdout.strip() == str(len(policy_names())), result.stderr
    output = CliRunner().invoke(app, ["eval", "--help"]).output
    help_text = " ".join(re.sub("[│╭╮╰╯─]", " ", output).split())  # the text of rich's wrapped panel
    for name in policy_names("planner"):
        assert f"{name}: {policy_entry(name).summary}" in help_text


def test_the_seeds_of_an_evaluation_follow_stochastic_not_the_name(nbv_dataset):
    from nbvtai.policies.base import Planner
    from nbvtai.workflows.evaluate import STOCHASTIC_SEEDS, EvalSpec, plan_evaluation

    class Sampler(Planner):
        name, stochastic = "sampler", True

    class RandomLooking(Planner):
        name = "random-looking"

    def seeds(policy):
        return plan_evaluation(EvalSpec(dataset=nbv_dataset, views=4, policy=policy, num_envs=2)).seeds

    assert seeds(Sampler()) == STOCHASTIC_SEEDS == (0, 1, 2, 3, 4)
    assert seeds(RandomLooking()) == (0,)
    assert seeds("random-hemisphere") == STOCHASTIC_SEEDS
    assert seeds("greedy-ig") == (0,)


# ------------------------------------------------------------------------------------ the ground truth


@pytest.fixture(scope="module")
def small_env(nbv_dataset):
    from nbvtai.envs.core import BatchedNBVEnv

    return BatchedNBVEnv(nbv_dataset, "test", num_envs=2, keep_points=True, **SMALL_CAMERA)


def _reachable(root: object, depth: int = 3) -> list[object]:
    """Every object reachable from ``root`` through public attributes (and a bound method's ``__self__``),
    ``depth`` steps deep."""
    found, frontier = [], [root]
    for _ in range(depth):
        following = []
        for item in frontier:
            for name in dir(item):
                if name.startswith("_"):
                    continue
                try:
                    value = getattr(item, name)
                except Exception:  # a property that needs a state this env is not in
                    continue
                if isinstance(value, int | float | str | bool | np.ndarray | type(None)):
                    continue
                following.append(value)
                owner = getattr(value, "__self__", None)
                if owner is not None:
                    following.append(owner)
        found.extend(following)
        frontier = following
    return found


def test_a_policys_view_of_the_env_leads_to_no_ground_truth(small_env):
    from nbvtai.data import Dataset
    from nbvtai.sim.coverage import CoverageTracker
    from nbvtai.sim.scene_bank import SceneBank

    env = small_env
    env.reset(seed=0, scene_ids=[0, 1])
    view = PolicyEnv(env)
    for name in ("coverage", "gt_points", "dataset", "scene_bank", "renderer"):
        with pytest.raises(AttributeError, match="privileged"):
            getattr(view, name)
    reachable = _reachable(view)
    assert not [item for item in reachable if isinstance(item, CoverageTracker | SceneBank | Dataset) or item is env]
    # The ground truth itself leads to the tracker (it is what privileged planners are given).
    assert any(isinstance(item, SceneBank) for item in _reachable(GroundTruth(env), depth=1))
    # The view is live: it reads the env's present state.
    np.testing.assert_array_equal(view.poses, env.poses)
    assert view.observation_space() == env.observation_space() and view.max_steps == env.max_steps


def test_planners_get_the_ground_truth_exactly_when_they_are_privileged(small_env):
    env = small_env
    view = PolicyEnv(env)
    oracle = make_planner("oracle-greedy", image_size=16)
    with pytest.raises(ValueError, match=r"'oracle-greedy' is privileged: it reads the ground truth"):
        oracle.reset(view, seed=0)
    with pytest.raises(ValueError, match="'greedy-ig' is not privileged"):
        make_planner("greedy-ig").reset(view, seed=0, ground_truth=GroundTruth(env))
    assert policy_inputs(oracle, env)[1] is not None and policy_inputs(make_planner("random"), env)[1] is None


def _fly_by_hand(planner, env, names, seed: int, views: int) -> np.ndarray:
    """(scenes, views, A, 5) poses of the evaluation protocol flown on the env itself, the way every planner
    was flown before it was given a view: the same scenes, seeds and steps as ``run_episodes``."""
    index = {name: k for k, name in enumerate(env.scene_names)}
    ids = [index[name] for name in names]
    obs, _ = env.reset(seed=seed * 1_000_003, scene_ids=ids)
    planner.reset(env, seed=seed * 1_000_003)
    poses = [env.poses.copy()]
    for _ in range(views - 1):
        obs, *_ = env.step(planner.act(env, obs))
        poses.append(env.poses.copy())
    return np.stack(poses, axis=1)


@pytest.mark.parametrize("name", ["uniform-hemisphere", "greedy-ig"])
def test_a_planner_without_the_ground_truth_flies_the_poses_it_flies_on_the_full_env(small_env, name):
    from nbvtai.workflows.evaluate import run_episodes

    env, views = small_env, 6
    names = env.scene_names[:2]
    options = {"fan_size": 16} if name == "greedy-ig" else {}
    episodes, _ = run_episodes(make_planner(name, **options), env.dataset, "test", views, (0,), env=env, scenes=names)
    evaluated = np.array([episode.poses_m_rad for episode in episodes], np.float32)
    by_hand = _fly_by_hand(make_planner(name, **options), env, names, seed=0, views=views)
    assert evaluated.shape == by_hand.shape == (2, views, 1, 5)
    np.testing.assert_array_equal(evaluated, by_hand)
    flown_m = np.linalg.norm(np.diff(evaluated[:, :, 0, :3], axis=1), axis=-1).sum(axis=1)
    assert flown_m.min() > 1.0  # the drones did fly
