"""The paper's evaluation protocol: T views per scene from the fixed first view, AUC / FCR / accuracy.

A policy is a baseline planner (by name, ``nbvtai.policies.registry``) or a trained policy
(``nbvtai.policies.learned``: a weights-only ``.safetensors`` file, or an SB3 zip the caller trusts).
Every test scene is evaluated in batches on the batched environment (the env class of the config's
``task``); the stochastic planners over several seeds. A policy acts on the env's view, and only a
privileged one is given the ground truth (``nbvtai.policies.base.policy_inputs``). The report (JSON
and CSV, ``nbvtai.reporting.reports``) records every episode's coverage curve, the poses of its views and
its metrics, the summary (mean and standard deviation), the config, a hash of the dataset's content, its
provenance (commit, command line, package versions) and the wall time.

Several drones per scene (``nbv eval --drones K``) share its map and the budget: T views in all, so each drone
takes T / K (T must be a multiple of K); the K first views are taken at reset, from the drones' start ring. The
episode's record counts views over all drones, in the order they were taken, the drones of one step by their
index: its coverage curve has one value per view (the coverage after that view, ``BatchedNBVEnv.view_coverage``),
so that AUC and FCR are over the same T views for every K, and each view records the pose of the drone that
took it (view i, from 0, is drone i mod K's); path length and collisions are summed over the drones.
"""

from __future__ import annotations

import functools
import hashlib
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nbvtai.config import EnvConfig, merge, to_dict
from nbvtai.data import Dataset
from nbvtai.envs.core import BatchedNBVEnv, resolve_config
from nbvtai.envs.registry import make_env
from nbvtai.files import file_sha256, provenance, source_sha256
from nbvtai.metrics import BUDGET_VIEWS, EpisodeMetrics, episode_metrics, summarize
from nbvtai.policies.base import Planner, policy_inputs
from nbvtai.policies.learned import LearnedPolicy, load_policy, observation_compatible
from nbvtai.policies.registry import make_planner
from nbvtai.reporting.export import DepthPoints, write_episode
from nbvtai.reporting.reports import REPORT_VERSION
from nbvtai.workflows.journal import EvaluationJournal, join_batches

STOCHASTIC_SEEDS = (0, 1, 2, 3, 4)
"""The default seeds of a stochastic policy's evaluation (the supplement's protocol); the others run seed 0."""


def drone_views(views: int, drones: int) -> int:
    """Views each of ``drones`` drones takes when they share a budget of ``views`` views in all (T / K).

    Raises:
        ValueError: fewer than one drone, or T not a multiple of K (each drone takes as many views).
    """
    if drones < 1:
        raise ValueError(f"drones must be at least 1, got {drones}")
    if views % drones:
        raise ValueError(
            f"views (T = {views}) must be a multiple of the drones ({drones}): each drone takes T / K views; "
            f"take T = {views - views % drones} or {views - views % drones + drones}"
        )
    return views // drones


def evaluation_env(
    policy: Planner,
    data: Dataset,
    split: str,
    views: int,
    config: str | Path | EnvConfig | None,
    num_envs: int,
    num_scenes: int,
    drones: int = 1,
) -> BatchedNBVEnv:
    """The env :func:`run_episodes` evaluates ``num_scenes`` scenes of ``split`` in, ``num_envs`` at a time, with
    ``drones`` drones per scene."""
    cfg = resolve_config(config)
    steps = drone_views(views, drones)
    # A planner may fly T views whatever the training episode length; a learned policy's pose history
    # has the length it was trained with, so its episodes end there (the curve is padded).
    if cfg.episode.max_steps < steps and not isinstance(policy, LearnedPolicy):
        cfg = merge(cfg, {"episode": {"max_steps": steps}})
    return make_env(
        data, split, num_envs=min(num_envs, num_scenes), num_drones=drones, config=cfg, seed=0, keep_points=True
    )


def evaluation_batches(seeds: Sequence[int], num_scenes: int, num_envs: int) -> list[tuple[int, int]]:
    """The batches of an evaluation, in the order of its episodes: ``(seed, index of the batch's first scene)``
    for every seed and every ``min(num_envs, num_scenes)`` consecutive scenes."""
    n = max(1, min(num_envs, num_scenes))
    return [(int(seed), start) for seed in seeds for start in range(0, num_scenes, n)]


def run_episodes(
    policy: Planner,
    dataset: str | Path | Dataset,
    split: str = "test",
    views: int = 30,
    seeds: Sequence[int] = (0,),
    config: str | Path | EnvConfig | None = None,
    num_envs: int = 16,
    scenes: Sequence[str] | None = None,
    on_batch: Callable[[float], None] | None = None,
    env: BatchedNBVEnv | None = None,
    batches: Sequence[tuple[int, int]] | None = None,
    export: str | Path | None = None,
    drones: int = 1,
) -> tuple[list[EpisodeMetrics], dict[str, Any]]:
    """Run ``policy`` for ``views`` views on every scene of ``split`` and every seed.

    Args:
        policy: a planner (or :class:`LearnedPolicy`).
        dataset: the dataset folder.
        split: the split to evaluate (the unseen test split by default).
        views: T, views per episode including the fixed first one (30 for houses, 20 for objects); with several
            drones, in all (the module docstring).
        seeds: the seeds; each gives one episode per scene.
        config: the env config (camera, grid, coverage voxel...); its ``max_steps`` is raised to T if lower.
        num_envs: scenes evaluated at once.
        scenes: a subset of the split's scene names.
        on_batch: called with the episodes done (progress bars): after every view of a batch with its share,
            ``len(batch) / views``, so that a bar moves with each view of a slow planner; the shares of a batch
            add up to its episodes.
        env: reuse an env built for this dataset and split (its num_envs decides the batch size).
        batches: the ``(seed, start)`` batches to run, of those :func:`evaluation_batches` lists (default:
            all, in that order). An episode depends only on its batch, so the batches of one evaluation can
            be shared out among processes (``nbvtai.workflows.scale_out``) and their episodes joined in this order.
        export: a folder to write each episode's reconstruction in (its fused depth points, trajectory and final
            occupancy grid, ``nbvtai.reporting.export``); the depth points are gathered view by view only then.
            One drone only: the files number one drone's views.
        drones: K, drones per scene in the env built here (an ``env`` given has its own ``num_drones``).

    Returns:
        The episodes' metrics, and facts for the report (e.g. the hemisphere radius per scene).
    """
    if views < 1:
        raise ValueError(f"views must be at least 1, got {views}")
    data = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
    names = list(scenes) if scenes is not None else data.scenes(split)
    if env is None:
        env = evaluation_env(policy, data, split, views, config, num_envs, len(names), drones)
    drones = env.num_drones
    steps = drone_views(views, drones)
    if export is not None and drones > 1:
        raise ValueError(f"export writes the views of one drone per scene; evaluate {drones} drones without it")
    index_of = {name: k for k, name in enumerate(env.scene_names)}
    missing = [n for n in names if n not in index_of]
    if missing:
        raise ValueError(f"scenes not in the env's split: {missing}")
    episodes: list[EpisodeMetrics] = []
    facts: dict[str, Any] = {}
    n = env.num_envs
    view, ground_truth = policy_inputs(policy, env)
    for seed, start in evaluation_batches(seeds, len(names), n) if batches is None else batches:
        batch = names[start : start + n]
        # A short last batch is padded with repeats of its first scene, whose episodes are dropped.
        ids = [index_of[name] for name in batch] + [index_of[batch[0]]] * (n - len(batch))
        obs, _ = env.reset(seed=int(seed) * 1_000_003 + start, scene_ids=ids)
        policy.reset(view, seed=int(seed) * 1_000_003 + start, ground_truth=ground_truth)
        # One value per view, the K views of a step in drone order (the module docstring).
        curves = np.zeros((n, views), np.float64)
        poses = np.zeros((views, n, 1, 5), np.float32)
        collided = np.zeros((views, n), bool)
        curves[:, :drones] = env.view_coverage
        poses[:drones] = np.moveaxis(env.poses, 1, 0)[:, :, None]
        # The reconstruction after each of Hestia's budgets, copied at those views only; the depth points of
        # every view only when exporting.
        snapshots: list[dict[int, np.ndarray]] = [{} for _ in batch]
        depth_points = None if export is None else DepthPoints(len(batch))
        _keep_view(env, drones, snapshots, depth_points)
        for t in range(1, steps):
            actions = policy.act(view, obs)
            obs, _, _, _, infos = env.step(actions)
            taken = slice(t * drones, (t + 1) * drones)
            curves[:, taken] = env.view_coverage
            poses[taken] = np.moveaxis(env.poses, 1, 0)[:, :, None]
            collided[taken] = [infos[a]["collision"] for a in env.possible_agents]
            _keep_view(env, (t + 1) * drones, snapshots, depth_points)
            if on_batch is not None:
                on_batch(len(batch) * drones / views)
        grids = None if export is None else (env.occupancy.log_odds(), env.occupancy.states(), env.occupancy.bounds)
        for k, name in enumerate(batch):
            scene = index_of[name]
            ended = _episode_end(env, k, steps) * drones
            episode = episode_metrics(
                curves[k, :ended],
                views,
                poses[:ended, k],
                collided[:ended, k],
                reconstructed=env.coverage.reconstructed_points(k),
                gt_points=env.gt_points(scene),
                scene=name,
                seed=int(seed),
                flown_m=float(env.flown_m[k].sum()),
                reconstructed_at_views=snapshots[k],
                placement=env.placements[k],
            )
            episodes.append(episode)
            if export is not None:
                write_episode(export, episode, depth_points.cloud(k), *(grid[k] for grid in grids))
        for key, value in policy.describe(view).items():
            per_scene = facts.setdefault(key, {})
            for k, name in enumerate(batch):
                per_scene[name] = value[k]
        if on_batch is not None:
            on_batch(len(batch) * drones / views)  # the last share: the batch's episodes are scored
    return episodes, facts


def _episode_end(env: BatchedNBVEnv, k: int, steps: int) -> int:
    """Steps (views of each drone) that belong to env k's episode (all ``steps`` unless it ended early; the rest
    is padding)."""
    return int(min(env.step_count[k], steps))


def _keep_view(
    env: BatchedNBVEnv, taken: int, snapshots: list[dict[int, np.ndarray]], depth_points: DepthPoints | None
) -> None:
    """After a batch's ``taken``-th view (in all, over the drones): keep each episode's reconstruction at a budget
    of :data:`BUDGET_VIEWS` (an episode that has ended keeps its last; with several drones only a budget that a
    step ends at, a multiple of K), and the view's depth points when exporting."""
    if taken in BUDGET_VIEWS:
        for k, kept in enumerate(snapshots):
            kept[taken] = env.coverage.reconstructed_points(k)
    if depth_points is not None:
        # An env whose episode has ended is frozen: its step count stays below the views of the batch.
        depth_points.add(env.last_frame, taken, env.step_count == taken)


@dataclass
class EvalSpec:
    """One evaluation: which policy, on which scenes, how. The one description every evaluation starts from:
    ``nbv eval``, an experiment's variants (``nbvtai.workflows.experiment.eval_spec``), the periodic evaluation
    of ``nbv train`` (``nbvtai.workflows.callback.periodic_evaluation``) and the Ray actors that share one out
    (``nbvtai.workflows.scale_out``); :func:`plan_evaluation` resolves it."""

    dataset: str | Path
    """The dataset folder (from ``nbv preprocess``)."""
    split: str = "test"
    """The split evaluated (the unseen test split by default)."""
    views: int = 30
    """T, views per episode including the fixed first one (30 for houses, 20 for objects)."""
    policy: str | Planner = ""
    """A baseline planner's registered name, or a planner object; unused with ``checkpoint``."""
    checkpoint: str | Path | None = None
    """A trained policy file (``.safetensors``; an SB3 zip only with ``trust``)."""
    policy_options: dict[str, Any] = field(default_factory=dict)
    """Keywords of the baseline planner (``{"beam_width": 64}``); the report's policy name carries them."""
    seeds: tuple[int, ...] | None = None
    """The seeds, one episode per scene each; None: :data:`STOCHASTIC_SEEDS` for a stochastic policy, else 0."""
    config: str | Path | EnvConfig | None = None
    """The env config of the evaluation (camera, grid, coverage voxel); None: a checkpoint's own, or the
    default for a baseline."""
    num_envs: int = 16
    """Scenes evaluated at once (the batch size)."""
    scenes: tuple[str, ...] | None = None
    """A subset of the split's scene names, in the order of the report's episodes; None: all of the split."""
    trust: bool = False
    """Allow ``checkpoint`` to be an SB3 zip, whose loading unpickles (and so can run) whatever it holds."""
    drones: int = 1
    """K, drones per scene sharing its map and the T views (T / K each; T must be a multiple of K)."""


@dataclass
class EvaluationPlan:
    """What an :class:`EvalSpec` resolves to: the policy loaded, its seeds, env config, dataset and scenes.
    Every process of a shared-out evaluation resolves the same plan from the same spec
    (``nbvtai.workflows.scale_out``)."""

    spec: EvalSpec
    planner: Planner
    name: str
    """The policy's name in the report."""
    seeds: tuple[int, ...]
    env_config: EnvConfig
    data: Dataset
    scenes: list[str]
    """The scenes evaluated, in the order of the report's episodes."""

    @property
    def batches(self) -> list[tuple[int, int]]:
        """Every batch of the evaluation, in the order of its episodes (:func:`evaluation_batches`)."""
        return evaluation_batches(self.seeds, len(self.scenes), self.spec.num_envs)

    @functools.cached_property
    def key(self) -> dict[str, Any]:
        """The evaluation key: everything its episodes depend on (the policy, by a baseline's name and options or
        a checkpoint file's SHA-256; the dataset's content; split, views, seeds, scenes, batch size; the env
        config; nbvtai's source). A report records it (``evaluation_key_sha256``), ``nbv eval --reuse`` and
        experiments keep a report of the same key, and a journal refuses batches of another. Computed once per
        plan (it hashes the checkpoint file). With several drones it holds their number too; a one-drone key has
        no such entry, and neither the one-drone key nor its report holds the ``drones`` settings, which one
        drone never reads (:func:`recorded_config`)."""
        checkpoint = self.spec.checkpoint
        drones = {} if self.spec.drones == 1 else {"num_drones": int(self.spec.drones)}
        return {
            "policy": self.name if checkpoint is None else None,
            "policy_options": dict(self.spec.policy_options),
            "checkpoint_sha256": None if checkpoint is None else file_sha256(checkpoint),
            "dataset_content_sha256": self.data.content_sha256(),
            "split": self.spec.split,
            "views": int(self.spec.views),
            "seeds": list(self.seeds),
            "scenes": list(self.scenes),
            "num_envs": int(self.spec.num_envs),
            **drones,
            "config": recorded_config(self.env_config, self.spec.drones),
            "source_sha256": source_sha256(),
        }

    @functools.cached_property
    def key_sha256(self) -> str:
        """SHA-256 of :attr:`key` (its JSON with sorted keys)."""
        return hashlib.sha256(json.dumps(self.key, sort_keys=True).encode()).hexdigest()


BatchRunner = Callable[
    [EvaluationPlan, Sequence[tuple[int, int]], Callable[[int], None] | None], tuple[list[EpisodeMetrics], dict]
]
"""Runs a plan's batches (calling ``on_batch`` with each batch's episode count as it finishes) and returns their
episodes and facts in the order of the batches: :class:`LocalBatches` here, ``nbvtai.workflows.scale_out.RayBatches``
on a Ray cluster."""


def recorded_config(env_config: EnvConfig, drones: int) -> dict[str, Any]:
    """The env config as an evaluation's key and report record it (:func:`nbvtai.config.to_dict`), without the
    ``drones`` settings where one drone flies: they only keep drones apart, so two one-drone evaluations that
    differ only in them are the same evaluation."""
    config = to_dict(env_config)
    if drones == 1:
        del config["drones"]
    return config


def plan_evaluation(spec: EvalSpec) -> EvaluationPlan:
    """Load the policy, its env config and the dataset an :class:`EvalSpec` names.

    Raises:
        ValueError: policy options for a checkpoint or a planner object, an unknown planner or option, or views
            that the drones cannot share equally (:func:`drone_views`).
        FileNotFoundError: a checkpoint without the config of its run, and no env config given.
    """
    drone_views(spec.views, spec.drones)
    env_config = resolve_config(spec.config)
    options = dict(spec.policy_options)
    if options and (spec.checkpoint is not None or not isinstance(spec.policy, str)):
        raise ValueError("policy options are keywords of a baseline planner named by --policy")
    if spec.checkpoint is not None:
        planner, saved = load_policy(spec.checkpoint, trust=spec.trust)
        if saved is not None:
            env_config = saved if spec.config is None else observation_compatible(env_config, saved)
        elif spec.config is None:
            # The policy file does not say which action map (box or orbit) or camera the policy knows.
            raise FileNotFoundError(
                f"{spec.checkpoint}: no config of its run beside it (<name>.yaml, or config.yaml beside it or one "
                "folder up); copy the run's config.yaml there, or pass the env config it was trained with"
            )
        name = planner.name
    elif isinstance(spec.policy, Planner):
        planner, name = spec.policy, spec.policy.name
    else:
        planner, name = make_planner(spec.policy, **options), policy_label(spec.policy, options)
    seeds = spec.seeds
    if seeds is None:
        seeds = STOCHASTIC_SEEDS if planner.stochastic else (0,)
    data = Dataset(spec.dataset)
    return EvaluationPlan(
        spec=spec,
        planner=planner,
        name=name,
        seeds=tuple(int(s) for s in seeds),
        env_config=env_config,
        data=data,
        scenes=list(spec.scenes) if spec.scenes is not None else data.scenes(spec.split),
    )


def policy_label(name: str, options: dict[str, Any]) -> str:
    """A baseline's name in reports and tables, with the options it was built with: ``oracle-beam (beam_width=64)``."""
    if not options:
        return name
    return f"{name} ({', '.join(f'{key}={value}' for key, value in options.items())})"


def plan_env(plan: EvaluationPlan, config: EnvConfig | None = None) -> BatchedNBVEnv:
    """The env a plan's batches run in (``config`` instead of the plan's, e.g. on another arch)."""
    spec = plan.spec
    return evaluation_env(
        plan.planner, plan.data, spec.split, spec.views, config or plan.env_config, spec.num_envs, len(plan.scenes),
        spec.drones,
    )  # fmt: skip


def run_plan_batches(
    plan: EvaluationPlan,
    batches: Sequence[tuple[int, int]],
    env: BatchedNBVEnv,
    on_batch: Callable[[int], None] | None = None,
    export: Path | None = None,
) -> tuple[list[EpisodeMetrics], dict[str, Any]]:
    """The episodes and facts of some of a plan's batches, in ``env`` (:func:`plan_env`); ``export``: see
    :func:`run_episodes`."""
    return run_episodes(
        plan.planner, plan.data, plan.spec.split, plan.spec.views, scenes=plan.scenes, on_batch=on_batch, env=env,
        batches=batches, export=export,
    )  # fmt: skip


class LocalBatches:
    """The :data:`BatchRunner` of one process: every batch in one env, one after the other.

    With ``journal`` (a folder), each batch is kept there as it finishes and the batches kept already are not
    run again, so a rerun of an interrupted evaluation runs only the rest and gives the report of an
    uninterrupted one (:class:`nbvtai.workflows.journal.EvaluationJournal`, as on Ray actors). With ``export``
    (a folder), every episode's reconstruction is written there too (``nbv eval --export``,
    :mod:`nbvtai.reporting.export`); every batch then runs, with no journal, so that the files are all of one run.
    """

    def __init__(self, journal: Path | None = None, export: str | Path | None = None) -> None:
        if journal is not None and export is not None:
            raise ValueError("an exporting evaluation runs every batch: it keeps no journal")
        self.journal = journal
        self.export = None if export is None else Path(export)

    def __call__(
        self, plan: EvaluationPlan, batches: Sequence[tuple[int, int]], on_batch: Callable[[int], None] | None = None
    ) -> tuple[list[EpisodeMetrics], dict[str, Any]]:
        if self.journal is None:
            return run_plan_batches(plan, batches, plan_env(plan), on_batch, export=self.export)
        journal = EvaluationJournal(self.journal, plan.key)
        results = journal.stored(batches, on_batch)
        env = None
        for k, batch in enumerate(batches):
            if k not in results:
                if env is None:  # built only when a batch is left to run
                    env = plan_env(plan)
                results[k] = run_plan_batches(plan, [batch], env, on_batch)
                journal.save(batch, results[k])
        return join_batches([results[k] for k in range(len(batches))])


local_batches = LocalBatches()
"""The :data:`BatchRunner` of :func:`run_plan` by default: one process, no journal."""


def evaluation_report(
    plan: EvaluationPlan, episodes: Sequence[EpisodeMetrics], facts: dict[str, Any], started: float
) -> dict[str, Any]:
    """The report of a plan's episodes (in :func:`evaluation_batches` order); ``started`` is the ``time.time()``
    the evaluation began at."""
    spec = plan.spec
    return {
        "report_version": REPORT_VERSION,
        "policy": plan.name,
        "policy_options": dict(spec.policy_options),
        "checkpoint": None if spec.checkpoint is None else str(spec.checkpoint),
        "dataset": str(plan.data.path),
        # The scenes' content and parameters (Dataset.content_sha256), not the manifest file's bytes.
        "dataset_content_sha256": plan.data.content_sha256(),
        # The ground truth coverage and accuracy were scored against ('all' or 'visible'; see nbvtai.reporting.tables).
        "gt": plan.data.gt,
        "split": spec.split,
        "views": int(spec.views),
        "seeds": list(plan.seeds),
        "num_scenes": len(plan.scenes),
        "depth_resolution": [plan.env_config.camera.depth_width, plan.env_config.camera.depth_height],
        "coverage_voxel_m": plan.env_config.coverage.voxel_size_m,
        # Only with several drones: every one-drone report keeps one layout, the record's.
        **({} if spec.drones == 1 else {"num_drones": int(spec.drones)}),
        "summary": summarize(episodes),
        "episodes": [asdict(e) for e in episodes],
        "facts": facts,
        "config": recorded_config(plan.env_config, spec.drones),
        "evaluation_key_sha256": plan.key_sha256,
        "provenance": provenance(),
        "wall_time_s": time.time() - started,
    }


def run_plan(
    plan: EvaluationPlan, on_batch: Callable[[int], None] | None = None, runner: BatchRunner | None = None
) -> dict[str, Any]:
    """Run every batch of a plan (here, or with ``runner``: a Ray cluster's ``RayBatches``) into its report."""
    started = time.time()
    episodes, facts = (runner or local_batches)(plan, plan.batches, on_batch)
    return evaluation_report(plan, episodes, facts, started)


def is_current(report: dict[str, Any] | None, plan: EvaluationPlan) -> bool:
    """Whether ``report`` was made by the evaluation ``plan`` describes (its recorded key is the plan's)."""
    return report is not None and report.get("evaluation_key_sha256") == plan.key_sha256


def evaluate(
    policy: str | Planner,
    dataset: str | Path,
    split: str = "test",
    views: int = 30,
    seeds: Sequence[int] | None = None,
    config: str | Path | EnvConfig | None = None,
    num_envs: int = 16,
    checkpoint: str | Path | None = None,
    scenes: Sequence[str] | None = None,
    on_batch: Callable[[int], None] | None = None,
    trust: bool = False,
    runner: BatchRunner | None = None,
    policy_options: dict[str, Any] | None = None,
    drones: int = 1,
) -> dict[str, Any]:
    """Evaluate a baseline (by name) or a checkpoint on a dataset split; return the report dict (the arguments
    are the fields of :class:`EvalSpec`; :func:`plan_evaluation` and :func:`run_plan` are its two steps).

    Stochastic planners (``random``, ``random-hemisphere``) default to seeds 0 to 4 (the supplement's protocol,
    :data:`STOCHASTIC_SEEDS`), the others to seed 0.
    ``checkpoint`` is a policy file (``.safetensors``); an SB3 zip loads only with ``trust`` (its loading
    unpickles, and so can run, whatever it holds), see :func:`nbvtai.policies.learned.load_policy`.
    ``runner`` runs the batches elsewhere (a Ray cluster: ``nbvtai.workflows.scale_out.RayBatches``); the report is
    the same. ``policy_options`` are keywords of the baseline planner (``{"beam_width": 64}``); the report's
    policy name carries them (:func:`policy_label`). ``drones`` share each scene and the T views (the module
    docstring).
    """
    spec = EvalSpec(
        dataset=dataset, split=split, views=views, policy=policy, checkpoint=checkpoint,
        policy_options=dict(policy_options or {}), seeds=None if seeds is None else tuple(seeds), config=config,
        num_envs=num_envs, scenes=None if scenes is None else tuple(scenes), trust=trust, drones=drones,
    )  # fmt: skip
    return run_plan(plan_evaluation(spec), on_batch, runner)
