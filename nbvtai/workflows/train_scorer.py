"""Training of the learned view scorer (:mod:`nbvtai.policies.scorer`): DAgger rounds of listwise ranking onto
each candidate view's true coverage gain (:class:`nbvtai.config.ScorerTrainConfig`).

Each round flies ``scenes_per_round`` training scenes, one episode each, and records every state it
reaches: the features of every candidate (what the scorer computes from its own map) and, for
``label_candidates`` of its allowed candidates (unvisited, clear move) drawn at random, their labels: the GT
voxels each would newly observe, counted on renders of the real mesh (``GroundTruth.candidate_gain``, as
``oracle-greedy``). Only these labels read the ground truth. Round 0 flies the baselines (uniform-hemisphere,
random-hemisphere and greedy-ig, one per batch in turn); every later round flies the scorer fitted after the
round before, taking a random allowed candidate with probability ``explore`` (DAgger: the scorer learns on the
states its own choices lead to).

After each round the network (going on from the round before's) is fitted to all states recorded so far, for
as many steps as the round's own states make, with a listwise loss: the cross-entropy
between the softmax of its scores over a state's labelled allowed candidates and the target softmax(gain / max
gain / temperature), so that the best candidates, the ones the policy takes, are ranked first. The fitted scorer is
then evaluated on the validation split; the round with the largest val AUC is the run's result.

The run folder holds, per round, its states (``round_<k>.npz``, no pickles) and its scorer
(``round_<k>.safetensors``), the log (``log.json``: samples, losses, val AUC and the wall time of labelling,
fitting and validation), ``config.yaml`` and the best round's scorer as ``best.safetensors`` with its env
config beside it (``best.yaml``). A rerun with the same folder resumes after the last complete round.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nbvtai.config import ScorerTrainConfig, to_dict
from nbvtai.data.dataset import Dataset, parse_source
from nbvtai.envs.registry import make_env
from nbvtai.files import write_atomically, write_json_atomically, write_npz_atomically
from nbvtai.policies.base import GroundTruth, PolicyEnv
from nbvtai.policies.baselines import candidate_renderer
from nbvtai.policies.registry import make_planner
from nbvtai.policies.scorer import ScorerPolicy, ViewScorer, save_scorer
from nbvtai.workflows.run_state import write_yaml

ROUND_TEACHERS = ("uniform-hemisphere", "random-hemisphere", "greedy-ig")
"""The planners round 0 flies, one batch each in turn."""
LOG = "log.json"


def round_scenes(config: ScorerTrainConfig, round_index: int) -> list[tuple[str, str, list[str]]]:
    """The scenes round ``round_index`` flies, per source: (dataset, split, names), drawn without replacement
    from all sources together (a new permutation each pass over them, from ``seed``)."""
    pool = []
    for source in config.train_sources:
        dataset, split = parse_source(source)
        pool += [(dataset, split, name) for name in Dataset(dataset).scenes(split)]
    if not pool:
        raise ValueError(f"train_sources {list(config.train_sources)} hold no scenes")
    per_pass = max(1, len(pool) // config.scenes_per_round)
    order = np.random.default_rng([config.seed, round_index // per_pass]).permutation(len(pool))
    first = (round_index % per_pass) * config.scenes_per_round
    chosen = sorted(order[first : first + config.scenes_per_round])
    grouped: dict[tuple[str, str], list[str]] = {}
    for k in chosen:
        dataset, split, name = pool[k]
        grouped.setdefault((dataset, split), []).append(name)
    return [(dataset, split, names) for (dataset, split), names in grouped.items()]


def collect_states(config: ScorerTrainConfig, round_index: int, scorer: ScorerPolicy,
                   progress: Callable[[int, int], None] | None = None) -> dict[str, np.ndarray]:  # fmt: skip
    """Fly round ``round_index``'s scenes and record every state (see the module docstring).

    Returns ``features`` (S, C, F) float32 of every candidate, ``candidates`` (S, K) int16 the K labelled ones
    (``label_candidates``), ``gains`` (S, K) int32 the true GT voxels each would newly observe, and ``allowed``
    (S, K) bool; states with no allowed labelled candidate or no gain among them are left out.
    """
    rng = np.random.default_rng([config.seed, 7, round_index])
    features, candidates, gains, allowed = [], [], [], []
    views = config.env.episode.max_steps
    batch, done = 0, 0
    sources = round_scenes(config, round_index)
    total = sum(len(names) for _, _, names in sources)
    for dataset, split, names in sources:
        env = make_env(dataset, split, num_envs=min(config.num_envs, len(names)), config=config.env, seed=0,
                       scenes=names)  # fmt: skip
        view, truth = PolicyEnv(env), GroundTruth(env)
        size = config.label_image_size
        renderer = candidate_renderer(None, env.scene_bank, env.config.camera, size, size)
        n = env.num_envs
        index_of = {name: k for k, name in enumerate(env.scene_names)}
        for start in range(0, len(names), n):
            chunk = names[start : start + n]
            ids = [index_of[name] for name in chunk] + [index_of[chunk[0]]] * (n - len(chunk))
            seed = config.seed * 1_000_003 + round_index * 10_007 + batch
            env.reset(seed=seed, scene_ids=ids)
            scorer.reset(view, seed=seed)
            teacher = None
            if round_index == 0:
                teacher = make_planner(ROUND_TEACHERS[batch % len(ROUND_TEACHERS)])
                teacher.reset(view, seed=seed)
            batch += 1
            for _ in range(1, views):
                state = scorer.features(view)
                mask = scorer.allowed(view)
                # Labels for a random subset of each state's allowed candidates: the ranking loss needs no more,
                # and the renders that count the true gains cost most of a round.
                picked = np.stack([_label_subset(mask[k], config.label_candidates, rng) for k in range(n)])
                poses_to_label = np.ascontiguousarray(np.take_along_axis(scorer.candidates, picked[..., None], axis=1))
                frame = renderer.render(truth.scene_poses(poses_to_label), env.scene_ids)
                gain = truth.candidate_gain(frame, poses_to_label)
                for k in range(len(chunk)):
                    labelled = mask[k][picked[k]]
                    if labelled.any() and gain[k][labelled].max() > 0:
                        features.append(state[k])
                        candidates.append(picked[k].astype(np.int16))
                        gains.append(gain[k].astype(np.int32))
                        allowed.append(labelled)
                if teacher is not None:
                    poses = teacher.next_poses(view)
                else:
                    poses = _choose(scorer, view, scorer.scores(state), mask, rng, config.explore)
                env.step(view.to_action(poses))
            done += len(chunk)
            if progress is not None:
                progress(done, total)
    c, f, k = scorer.candidates.shape[1], len(scorer.features_used), config.label_candidates
    return {
        "features": np.stack(features) if features else np.zeros((0, c, f), np.float32),
        "candidates": np.stack(candidates) if candidates else np.zeros((0, k), np.int16),
        "gains": np.stack(gains) if gains else np.zeros((0, k), np.int32),
        "allowed": np.stack(allowed) if allowed else np.zeros((0, k), bool),
    }


def _label_subset(allowed: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` candidate indices to label: allowed ones first, drawn at random, then (when fewer are allowed)
    others, whose labels the loss ignores."""
    options, others = np.nonzero(allowed)[0], np.nonzero(~allowed)[0]
    order = np.concatenate([rng.permutation(options), rng.permutation(others)])
    return order[: min(count, len(order))] if len(order) >= count else np.resize(order, count)


def _choose(scorer: ScorerPolicy, env: PolicyEnv, scores: np.ndarray, allowed: np.ndarray, rng: np.random.Generator,
            explore: float) -> np.ndarray:  # fmt: skip
    """The poses of the scorer's choice per env (a random allowed candidate with probability ``explore``);
    marks them visited. An env with no allowed candidate holds its pose."""
    poses = env.poses.copy()
    for k in range(env.num_envs):
        options = np.nonzero(allowed[k])[0]
        if options.size == 0:
            continue
        if rng.random() < explore:
            pick = int(rng.choice(options))
        else:
            pick = int(options[np.argmax(scores[k, options])])
        poses[k, 0] = scorer.candidates[k, pick]
        scorer.visited[k, pick] = True
    return poses.astype(np.float32)


def ranking_targets(gains: np.ndarray, allowed: np.ndarray, temperature: float) -> np.ndarray:
    """(S, C) target distributions: softmax(gain / the state's largest allowed gain / ``temperature``) over
    each state's allowed candidates, 0 elsewhere."""
    g = gains.astype(np.float64)
    top = np.maximum(np.where(allowed, g, 0.0).max(axis=1, keepdims=True), 1.0)
    logits = np.where(allowed, g / top / temperature, -np.inf)
    logits -= logits.max(axis=1, keepdims=True)
    weights = np.exp(logits)
    return weights / weights.sum(axis=1, keepdims=True)


def fit_scorer(network: ViewScorer, states: dict[str, np.ndarray], config: ScorerTrainConfig, seed: int,
               states_per_epoch: int | None = None) -> list[float]:  # fmt: skip
    """Fit ``network`` to ``states`` by the listwise loss (module docstring); returns the mean loss per epoch.

    Each of ``config.epochs`` epochs takes ``states_per_epoch`` states (default: all) at random from ``states``,
    without replacement, in batches of ``config.batch_states``: a round continues the network of the round
    before on all the states so far for as many steps as its own states make, so a round's fit costs the same
    however many rounds came before it.
    """
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    count = len(states["features"]) if states_per_epoch is None else min(states_per_epoch, len(states["features"]))
    features = torch.from_numpy(states["features"])
    labelled = torch.from_numpy(states["candidates"].astype(np.int64))
    allowed = torch.from_numpy(states["allowed"])
    targets = torch.from_numpy(ranking_targets(states["gains"], states["allowed"], config.temperature)).float()
    optimizer = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
    network.train()
    losses = []
    for _ in range(config.epochs):
        order = rng.permutation(len(features))[:count]
        total = 0.0
        for first in range(0, len(order), config.batch_states):
            rows = torch.from_numpy(order[first : first + config.batch_states])
            # Every candidate is scored (the context is their mean); the loss ranks the labelled ones.
            scores = network(features[rows]).gather(1, labelled[rows]).masked_fill(~allowed[rows], -1e9)
            loss = -(targets[rows] * torch.log_softmax(scores, dim=1)).sum(dim=1).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(rows)
        losses.append(total / max(1, len(order)))
    network.eval()
    return losses


def validate(config: ScorerTrainConfig, scorer: ScorerPolicy) -> dict[str, float]:
    """Val AUC and FCR of ``scorer`` (means over the episodes of ``eval_split``, in %)."""
    from nbvtai.workflows.evaluate import run_episodes

    episodes, _ = run_episodes(scorer, config.eval_dataset, config.eval_split, config.eval_views,
                               config=config.env, num_envs=config.num_envs)  # fmt: skip
    return {
        "val_auc": 100.0 * float(np.mean([e.auc for e in episodes])),
        "val_fcr": 100.0 * float(np.mean([e.final_coverage for e in episodes])),
        "val_episodes": len(episodes),
    }


def train_scorer(config: ScorerTrainConfig, out: str | Path, resume: bool = False,
                 progress: Callable[[str, int, int], None] | None = None) -> dict[str, Any]:  # fmt: skip
    """Run the rounds of ``config`` into the run folder ``out``; return the log.

    ``progress(task, done, total)`` is called as scenes are labelled. With ``resume`` (or when ``out`` holds
    complete rounds of the same config) the rounds already complete are read back, not flown again.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = to_dict(config)
    log_path = out / LOG
    log: dict[str, Any] = {"config": settings, "rounds": []}
    if log_path.is_file():
        previous = json.loads(log_path.read_text(encoding="utf-8"))
        # More or fewer rounds continue a run; any other setting would change the rounds already done.
        if {**previous.get("config", {}), "rounds": None} != {**settings, "rounds": None}:
            raise ValueError(f"{out}: holds a run of another config; give a new folder (or the same config)")
        previous["config"] = settings
        log = previous
    elif any(out.iterdir()) and not resume:
        raise ValueError(f"{out}: not empty and holds no scorer run ({LOG})")
    write_yaml(out / "config.yaml", settings)
    torch.manual_seed(config.seed)
    scorer = ScorerPolicy(config.scorer)  # a fresh network of the settings' features and width
    states: dict[str, list[np.ndarray]] = {"features": [], "candidates": [], "gains": [], "allowed": []}
    for entry in log["rounds"]:
        with np.load(out / f"round_{entry['round']}.npz", allow_pickle=False) as saved:
            for key in states:
                states[key].append(saved[key])
    if log["rounds"]:
        last = log["rounds"][-1]["round"]
        from nbvtai.policies.learned import load_policy

        scorer, _ = load_policy(out / f"round_{last}.safetensors")
    for round_index in range(len(log["rounds"]), config.rounds):
        began = time.perf_counter()
        def advance(done: int, total: int, task: str = f"round {round_index}: labelling") -> None:
            if progress is not None:
                progress(task, done, total)

        collected = collect_states(config, round_index, scorer, advance)
        write_npz_atomically(out / f"round_{round_index}.npz", collected)
        labelled = time.perf_counter()
        for key in states:
            states[key].append(collected[key])
        joined = {key: np.concatenate(value) for key, value in states.items()}
        # The network goes on from the round before's (a copy: that round's file keeps its weights).
        network = ViewScorer(len(scorer.features_used), hidden=config.scorer.hidden)
        if round_index > 0:
            network.load_state_dict(scorer.network.state_dict())
        losses = fit_scorer(network, joined, config, seed=config.seed + round_index,
                            states_per_epoch=len(collected["features"]))  # fmt: skip
        fitted = time.perf_counter()
        scorer = ScorerPolicy(config.scorer, network)
        if progress is not None:
            progress(f"round {round_index}: validating", 0, 1)
        scores = validate(config, scorer)
        validated = time.perf_counter()
        save_scorer(out / f"round_{round_index}.safetensors", network, config.scorer,
                    facts={"round": round_index, "states": int(len(joined["features"])), **scores})  # fmt: skip
        log["rounds"].append({
            "round": round_index,
            "scenes": sum(len(names) for _, _, names in round_scenes(config, round_index)),
            "states": int(len(collected["features"])),
            "states_total": int(len(joined["features"])),
            "loss_first_epoch": losses[0],
            "loss_last_epoch": losses[-1],
            **scores,
            "label_s": labelled - began,
            "fit_s": fitted - labelled,
            "validate_s": validated - fitted,
        })  # fmt: skip
        best = max(log["rounds"], key=lambda entry: entry["val_auc"])
        log["best_round"] = best["round"]
        write_json_atomically(log_path, log)
        if best["round"] == round_index:
            weights = (out / f"round_{round_index}.safetensors").read_bytes()
            write_atomically(out / "best.safetensors", lambda tmp, data=weights: tmp.write_bytes(data))
            write_yaml(out / "best.yaml", settings)
    return log

