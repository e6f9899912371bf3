"""Cooperative drones: the separation rule, the start ring, the per-view coverage, the planners' split of the work,
``nbv eval --drones K`` and ``nbv table --drones``, and training with several drones per scene."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.config import ConfigError, EnvConfig, from_dict, merge
from nbvtai.envs.actions import PoseSpace, SeparationRule, closest_approach_m

runner = CliRunner()
SMALL = {"depth_size": 32, "gray_size": 16, "max_steps": 6, "gray_history": 2, "voxel_size_m": 0.4}


def _rule(check: str = "path", min_separation_m: float = 2.0) -> SeparationRule:
    config = merge(EnvConfig(), {"collision": {"check": check}, "drones": {"min_separation_m": min_separation_m}})
    return SeparationRule(config, PoseSpace(config))


# ------------------------------------------------------------------------------------ the rule, no kernels


def test_closest_approach_of_two_flights_is_hand_computed():
    # A flies (0,0,0) -> (4,0,0) while B flies (4,1,0) -> (0,1,0): they pass each other at half way, 1 m apart.
    a = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    b = np.array([[4.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    assert closest_approach_m(a, b) == pytest.approx(1.0)
    # B holds (2, 3, 0): A comes closest at (2, 0, 0), 3 m away; the ends are sqrt(13) m away.
    assert closest_approach_m(a, np.array([[2.0, 3.0, 0.0]] * 2)) == pytest.approx(3.0)
    # One waypoint each (a teleport): the distance of the points, 3-4-5.
    assert closest_approach_m(np.array([[0.0, 0.0, 0.0]]), np.array([[3.0, 4.0, 0.0]])) == pytest.approx(5.0)
    # Two legs: the second leg's closest point counts (A turns towards B's point at (4, 4): 1 m left at its end).
    bent = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 3.0, 0.0]])
    assert closest_approach_m(bent, np.array([[4.0, 4.0, 0.0]] * 3)) == pytest.approx(1.0)


@pytest.mark.parametrize("check", ["path", "pose"])
def test_two_drones_sent_to_one_point_the_second_holds(check):
    rule = _rule(check)
    start = np.array([[[0.0, 0.0, 10.0], [0.0, 6.0, 10.0]]])
    end = np.array([[[5.0, 3.0, 8.0], [5.0, 3.0, 8.0]]])
    blocked = rule.blocked(start, end, np.ones((1, 2), bool))
    assert blocked.tolist() == [[False, True]]


def test_drones_exactly_at_the_bound_are_allowed_and_just_inside_it_blocked():
    rule = _rule("pose")
    start = np.array([[[0.0, 0.0, 10.0], [0.0, 8.0, 10.0]]])
    at_bound = np.array([[[0.0, 0.0, 5.0], [0.0, 2.0, 5.0]]])  # 2 m apart, exactly the bound
    assert not rule.blocked(start, at_bound, np.ones((1, 2), bool)).any()
    inside = np.array([[[0.0, 0.0, 5.0], [0.0, 1.875, 5.0]]])  # 1.875 m apart
    assert rule.blocked(start, inside, np.ones((1, 2), bool)).tolist() == [[False, True]]


def test_the_path_rule_blocks_crossing_flights_the_pose_rule_lets_pass():
    # A flies (0,-4) -> (0,4) and B (-4,0) -> (4,0) at 5 m: they meet at the origin half way; A's path stays 4 m
    # from B's start, and the ends are 5.66 m apart.
    start = np.array([[[0.0, -4.0, 5.0], [-4.0, 0.0, 5.0]]])
    end = np.array([[[0.0, 4.0, 5.0], [4.0, 0.0, 5.0]]])
    moving = np.ones((1, 2), bool)
    assert _rule("path").blocked(start, end, moving).tolist() == [[False, True]]
    assert not _rule("pose").blocked(start, end, moving).any()
    assert not _rule("path", min_separation_m=0.0).blocked(start, end, moving).any()  # 0: the rule is off


def test_a_drone_is_compared_with_later_drones_where_they_are_and_with_a_blocked_one_holding():
    rule = _rule("pose")
    # Drone 0 moves onto drone 1's current place: blocked, though drone 1 leaves it in the same step.
    start = np.array([[[0.0, 0.0, 5.0], [6.0, 0.0, 5.0], [0.0, 9.0, 5.0]]])
    end = np.array([[[6.0, 0.0, 5.0], [9.0, 0.0, 5.0], [0.0, 1.0, 5.0]]])
    # Drone 2 would land 1 m from drone 0's start, where the blocked drone 0 holds: blocked too.
    assert rule.blocked(start, end, np.ones((1, 3), bool)).tolist() == [[True, False, True]]
    # A drone that does not move (it collided) holds its start, and is never blocked itself.
    assert rule.blocked(start, end, np.array([[False, True, True]])).tolist() == [[False, False, True]]


def test_min_separation_is_validated_and_named():
    assert EnvConfig().drones.min_separation_m == 2.0
    with pytest.raises(ConfigError, match="drones.min_separation_m"):
        from_dict(EnvConfig, {"drones": {"min_separation_m": -1.0}}, source="env.yaml")
    with pytest.raises(ConfigError, match="unknown key 'drones.separation'"):
        from_dict(EnvConfig, {"drones": {"separation": 1.0}}, source="env.yaml")


def test_a_greedy_drone_does_not_take_a_candidate_too_close_to_one_taken_before_it():
    from nbvtai.policies.baselines import _apart

    config = merge(EnvConfig(), {"collision": {"check": "pose"}})
    env = SimpleNamespace(
        num_drones=2,
        config=config,
        pose_space=PoseSpace(config),
        poses=np.array([[[9.0, 0.0, 5.0, 0.3, math.pi], [-9.0, 0.0, 5.0, 0.3, 0.0]]], np.float32),
        orbit_centres=lambda: None,  # the dataset's placement
    )
    chosen = env.poses.copy()
    chosen[0, 0, :3] = (0.0, 9.0, 5.0)  # drone 0 takes (0, 9, 5) in this step
    candidates = np.zeros((1, 3, 5), np.float32)
    candidates[0, :, :3] = [(0.0, 9.0, 5.0), (1.0, 9.5, 5.0), (0.0, 6.0, 5.0)]  # 0 m, 1.12 m and 3 m from it
    assert _apart(env, 1, candidates, chosen).tolist() == [[False, False, True]]
    # Drone 0 is compared with drone 1 where it is: a candidate 1 m from (-9, 0, 5) is refused.
    candidates[0, 0, :3] = (-8.0, 0.0, 5.0)
    assert _apart(env, 0, candidates, chosen)[0, 0] == np.False_


# ------------------------------------------------------------------------------------ the env


@pytest.fixture(scope="module")
def pair(nbv_dataset):
    from nbvtai.envs import BatchedNBVEnv

    return BatchedNBVEnv(nbv_dataset, "train", num_envs=1, num_drones=2, seed=0, **SMALL)


def _to(env, *poses):
    """The (1, A, 5) action that sends drone a to poses[a] = (x, y, z, pitch_deg, yaw_deg)."""
    target = np.array([[[x, y, z, math.radians(p), math.radians(w)] for x, y, z, p, w in poses]])
    return env.pose_space.to_action(target)


def test_drones_start_on_a_ring_around_the_start_pose(pair):
    pair.reset(scene_ids=[0])
    # Two drones 1.5 x 2 m apart: 1.5 m either side of (0, 0, 10.1), both looking straight down.
    np.testing.assert_allclose(pair.poses[0, :, :3], [[1.5, 0.0, 10.1], [-1.5, 0.0, 10.1]], atol=1e-6)
    np.testing.assert_allclose(pair.poses[0, :, 3], math.pi / 2, atol=1e-6)


def test_the_second_drone_sent_where_the_first_goes_is_held_as_a_collision(pair):
    pair.reset(scene_ids=[0])
    start, before = pair.poses.copy(), pair.coverage.ratio()[0]
    _, rewards, terminations, _, infos = pair.step(_to(pair, (11, 0, 6, 20, 180), (11, 0, 6, 20, 180)))
    np.testing.assert_allclose(pair.poses[0, 0, :3], [11.0, 0.0, 6.0], atol=1e-5)
    np.testing.assert_array_equal(pair.poses[0, 1], start[0, 1])  # never left
    assert pair.too_close.tolist() == [[False, True]]
    assert infos["drone_1"]["collision"][0] and not infos["drone_0"]["collision"][0]
    # The collision rule's consequence (on_collision: terminate): the episode ends with the penalty.
    gain = pair.coverage.ratio()[0] - before
    assert terminations["drone_0"][0]
    assert rewards["drone_0"][0] == pytest.approx(20.0 * gain + pair.config.reward.collision_penalty, abs=1e-5)
    assert pair.flown_m[0, 1] == 0.0 and pair.flown_m[0, 0] > 10.0


def test_refuse_mode_keeps_the_blocked_drone_and_goes_on(nbv_dataset):
    from nbvtai.envs import BatchedNBVEnv

    env = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, num_drones=2, seed=0, on_collision="refuse", **SMALL)
    env.reset(scene_ids=[0])
    _, _, terminations, truncations, _ = env.step(_to(env, (11, 0, 6, 20, 180), (11, 1, 6, 20, 180)))
    assert env.too_close.tolist() == [[False, True]] and not terminations["drone_0"][0]
    _, _, terminations, _, _ = env.step(_to(env, (11, 0, 6, 20, 180), (-11, 0, 6, 20, 0)))
    assert not env.too_close.any() and not terminations["drone_0"][0]
    np.testing.assert_allclose(env.poses[0, 1, :3], [-11.0, 0.0, 6.0], atol=1e-5)


def test_view_coverage_counts_the_drones_views_in_turn(nbv_dataset, pair):
    """The coverage after each view of the pair equals that of one drone taking the same views one by one."""
    from nbvtai.envs import BatchedNBVEnv

    pair.reset(scene_ids=[0])
    at_reset = pair.view_coverage[0].copy()
    move = (11, 0, 6, 20, 180)
    pair.step(_to(pair, move, (-11, 0, 6, 20, 0)))
    assert pair.view_coverage[0, -1] == pair.coverage.ratio()[0]
    # One drone from drone 0's start, then to drone 1's start, then to drone 0's first move: views 1, 2 and 3.
    config = merge(EnvConfig(), {"episode": {"start_pose": [1.5, 0.0, 10.1, 90.0, 0.0]}})
    single = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, config=config, **SMALL)
    single.reset(scene_ids=[0])
    assert single.coverage.ratio()[0] == pytest.approx(at_reset[0], abs=1e-12)
    single.step(_to(single, (-1.5, 0, 10.1, 90, 0)))
    assert single.coverage.ratio()[0] == pytest.approx(at_reset[1], abs=1e-12)
    single.step(_to(single, move))
    assert single.coverage.ratio()[0] == pytest.approx(pair.view_coverage[0, 0], abs=1e-12)
    assert at_reset[1] <= pair.view_coverage[0, 0] <= pair.view_coverage[0, 1]


# ------------------------------------------------------------------------------------ the planners


def _pairwise_m(poses: np.ndarray) -> np.ndarray:
    positions = poses[..., :3].astype(np.float64)
    distance = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
    return distance[:, ~np.eye(poses.shape[1], dtype=bool)]


def test_uniform_hemisphere_splits_its_schedule_into_contiguous_arcs(nbv_dataset):
    from nbvtai.envs import BatchedNBVEnv
    from nbvtai.policies.baselines import UniformHemispherePlanner

    env = BatchedNBVEnv(nbv_dataset, "test", num_envs=2, num_drones=2, seed=0, **SMALL)
    env.reset(scene_ids=[0, 1])
    planner = UniformHemispherePlanner()
    planner.reset(env)
    for step in range(3):
        poses = planner.next_poses(env)
        # Drone 0 flies poses 0, 1, 2 of the 30, drone 1 poses 15, 16, 17: each move one step of the schedule.
        np.testing.assert_allclose(poses[:, 0], planner.schedules[:, step], atol=1e-6)
        np.testing.assert_allclose(poses[:, 1], planner.schedules[:, 15 + step], atol=1e-6)
        env.step(env.to_action(poses))
        assert not env.collided.any() and _pairwise_m(env.poses).min() >= 2.0
    assert planner.visited.sum(axis=1).tolist() == [6, 6]


@pytest.mark.parametrize("name", ["random-hemisphere", "greedy-ig", "random"])
def test_planners_keep_the_drones_apart_and_never_share_a_pose(nbv_dataset, name):
    from nbvtai.envs import BatchedNBVEnv
    from nbvtai.policies.registry import make_planner

    env = BatchedNBVEnv(nbv_dataset, "test", num_envs=2, num_drones=4, seed=0, **SMALL)
    env.reset(scene_ids=[0, 1])
    planner = make_planner(name)
    planner.reset(env, seed=0)
    for _ in range(4):
        env.step(planner.act(env))
        assert not env.too_close.any() and not env.collided.any()
        assert _pairwise_m(env.poses).min() >= 2.0


def test_the_beam_oracle_refuses_several_drones(nbv_dataset):
    from nbvtai.envs import BatchedNBVEnv
    from nbvtai.policies.base import policy_inputs
    from nbvtai.policies.registry import make_planner

    env = BatchedNBVEnv(nbv_dataset, "test", num_envs=1, num_drones=2, seed=0, **SMALL)
    env.reset(scene_ids=[0])
    planner = make_planner("oracle-beam")
    view, ground_truth = policy_inputs(planner, env)
    with pytest.raises(ValueError, match="one drone per env, the env has 2"):
        planner.reset(view, ground_truth=ground_truth)


# ------------------------------------------------------------------------------------ nbv eval --drones


@pytest.fixture(scope="module")
def drone_reports(nbv_dataset, small_config, tmp_path_factory):
    """Reports of uniform-hemisphere at T = 8 with 1 and 2 drones, through the CLI."""
    folder = tmp_path_factory.mktemp("drones")
    paths = {}
    for drones in (1, 2):
        out = folder / f"uniform_k{drones}.json"
        args = ["eval", "--policy", "uniform-hemisphere", "--dataset", str(nbv_dataset), "--views", "8",
                "--out", str(out), "--config", str(small_config), "--drones", str(drones)]  # fmt: skip
        result = runner.invoke(app, args)
        assert result.exit_code == 0, result.output
        paths[drones] = out
    return paths


def test_eval_with_two_drones_records_every_view_in_turn(drone_reports, nbv_dataset):
    from nbvtai.metrics import coverage_auc
    from nbvtai.reporting.reports import read_report
    from nbvtai.reporting.show import replay_episode

    report = read_report(drone_reports[2])
    assert report["num_drones"] == 2 and report["views"] == 8
    assert report["config"]["drones"] == {"min_separation_m": 2.0}
    for episode in report["episodes"]:
        curve, poses = episode["coverage_curve"], np.asarray(episode["poses_m_rad"])
        assert len(curve) == 8 and poses.shape == (8, 1, 5)
        # Views 1 and 2 are the drones' start views, 3 and 4 their first moves (the schedule's poses 0 and 15).
        np.testing.assert_allclose(poses[:2, 0, :3], [[1.5, 0.0, 10.1], [-1.5, 0.0, 10.1]], atol=1e-6)
        assert np.all(np.diff(curve) >= 0) and episode["auc"] == pytest.approx(coverage_auc(curve, 8))
        # One drone taking the recorded views one after another sees the recorded curve, view for view.
        replay = replay_episode(report, episode, nbv_dataset)
        np.testing.assert_allclose(replay.coverage_curve, curve, atol=1e-9)


def test_one_drone_reports_and_keys_hold_no_drone_settings(drone_reports, nbv_dataset, small_config):
    from nbvtai.reporting.reports import read_report
    from nbvtai.workflows.evaluate import EvalSpec, plan_evaluation

    single = read_report(drone_reports[1])
    assert "num_drones" not in single and "drones" not in single["config"]

    def key(drones: int) -> dict:
        spec = EvalSpec(nbv_dataset, views=8, policy="uniform-hemisphere", config=small_config, drones=drones)
        return plan_evaluation(spec).key

    one, two = key(1), key(2)
    assert "num_drones" not in one and "drones" not in one["config"]
    assert two["num_drones"] == 2 and two["config"]["drones"] == {"min_separation_m": 2.0}
    assert {k: v for k, v in two.items() if k not in ("num_drones", "config")} == {
        k: v for k, v in one.items() if k != "config"
    }
    assert single["evaluation_key_sha256"] == plan_evaluation(
        EvalSpec(nbv_dataset, views=8, policy="uniform-hemisphere", config=small_config)
    ).key_sha256


def test_eval_refuses_views_the_drones_cannot_share_and_export_with_drones(nbv_dataset, tmp_path):
    args = ["eval", "--policy", "uniform-hemisphere", "--dataset", str(nbv_dataset), "--out", str(tmp_path / "r.json")]
    result = runner.invoke(app, [*args, "--views", "30", "--drones", "4"])
    assert result.exit_code != 0 and "multiple of the drones (4)" in result.output and "28 or 32" in result.output
    result = runner.invoke(app, [*args, "--views", "8", "--drones", "2", "--export", str(tmp_path / "x")])
    assert result.exit_code != 0 and "without --drones" in result.output


def test_drones_table_of_the_reports(drone_reports):
    from nbvtai.reporting.reports import read_report
    from nbvtai.reporting.tables import drones_table, results_table

    reports = [read_report(drone_reports[k]) for k in (2, 1)]
    lines = drones_table(reports).splitlines()
    assert lines[0].startswith("| policy | drones | AUC % | FCR % | views to 90 % |")
    assert [line.split(" | ")[1] for line in lines[2:]] == ["1", "2"]  # sorted by drones
    with pytest.raises(ValueError, match="num_drones is 2 but"):
        results_table([reports[1], reports[0]])


# ------------------------------------------------------------------------------------ the table, by hand


def _report(drones: int, curve: list[float], positions: list[tuple[float, float, float]]) -> dict:
    poses = [[[*p, 0.0, 0.0]] for p in positions]
    return {
        "policy": "p", "seeds": [0], "split": "test", "views": len(curve), "num_scenes": 1, "gt": "all",
        "depth_resolution": [48, 48], "coverage_voxel_m": 0.4, "config": {"collision": {"check": "path"}},
        "summary": {"auc": {"mean": float(np.mean(curve))}, "final_coverage": {"mean": curve[-1]}},
        "episodes": [{"coverage_curve": curve, "poses_m_rad": poses}],
        **({} if drones == 1 else {"num_drones": drones}),
    }  # fmt: skip


def test_drones_table_views_and_flight_time_to_90_percent_by_hand():
    from nbvtai.reporting.tables import drones_table, mission_path_m, views_to_coverage

    # One drone: 0 -> 3 -> 7 m along x, 90 % after view 3 (after 7 m, 3.5 s at 2 m/s).
    one = _report(1, [0.2, 0.5, 0.95, 0.97], [(0, 0, 0), (3, 0, 0), (7, 0, 0), (7, 4, 0)])
    # Two drones, views in turn: drone 0 at (0,0,0), (0,6,0); drone 1 at (2,0,0), (2,0,8). 90 % after view 4, the
    # end of step 2: drone 0 has flown 6 m, drone 1 8 m, so the mission took 8 m, 4 s.
    two = _report(2, [0.2, 0.4, 0.6, 0.92], [(0, 0, 0), (2, 0, 0), (0, 6, 0), (2, 0, 8)])
    assert views_to_coverage(one["episodes"][0]["coverage_curve"]) == 3
    assert views_to_coverage([0.1, 0.5]) is None
    assert mission_path_m(two["episodes"][0]["poses_m_rad"], 4, 2) == pytest.approx(8.0)
    assert mission_path_m(two["episodes"][0]["poses_m_rad"], 2, 2) == 0.0  # step 1: the start views
    lines = drones_table([two, one]).splitlines()
    assert lines[2] == "| p | 1 | 65.50 | 97.00 | 3.0 | 1/1 | 3.5 | 5.5 |"
    assert lines[3] == "| p | 2 | 53.00 | 92.00 | 4.0 | 1/1 | 4.0 | 4.0 |"
    short = _report(2, [0.2, 0.4, 0.6, 0.8], [(0, 0, 0), (2, 0, 0), (0, 6, 0), (2, 0, 8)])
    assert drones_table([short]).splitlines()[2] == "| p | 2 | 50.00 | 80.00 | not reached | 0/1 | not reached | 4.0 |"


# ------------------------------------------------------------------------------------ training


def test_training_with_two_drones_sharing_each_map(nbv_dataset, tmp_path, tiny_train_config):
    import yaml

    from nbvtai.reporting.reports import read_report

    config = tiny_train_config(nbv_dataset, num_drones=2, total_timesteps=256)
    path = tmp_path / "train.yaml"
    path.write_text(yaml.safe_dump(config))
    run = tmp_path / "run"
    result = runner.invoke(app, ["train", "--config", str(path), "--out", str(run)])
    assert result.exit_code == 0, result.output
    summary = yaml.safe_load((run / "summary.yaml").read_text())
    assert summary["steps"] == 256  # 2 envs x 2 drones = 4 sub-environments, 2 rollouts of 32 steps each
    # The trained policy flies each of K drones on its own observation.
    out = tmp_path / "k2.json"
    args = ["eval", "--checkpoint", str(run / "best.safetensors"), "--dataset", str(nbv_dataset), "--views", "4",
            "--drones", "2", "--out", str(out)]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    report = read_report(out)
    assert report["num_drones"] == 2 and all(1 <= len(e["coverage_curve"]) <= 4 for e in report["episodes"])
