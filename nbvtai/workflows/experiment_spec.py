"""Experiments: named variants of one training config, each trained, evaluated and tabulated (``nbv experiment``).

An experiment file (YAML, loaded strictly: an unknown key or a bad override is a :class:`ConfigError`
naming the file and the key, before anything trains) reads::

    base: ../train_cpu.yaml           # the TrainConfig every variant starts from
    eval:                             # how every variant's checkpoint is evaluated
      config: ../eval_cpu.yaml        # EnvConfig of the evaluation (camera, coverage voxel)
      views: 30
      splits: [val, test]             # one column pair per split; the coverage plot shows the last
      seeds: [0]
      scenes: 0                       # the first this many scenes of each split (0: all)
      checkpoint: best                # best.safetensors (best periodic AUC on the run's eval_split) or last
    paper: {source: "GenNBV, Table 3"}   # optional: where the published figures come from
    variants:
      grid_only:
        overrides: {policy: {use_gray: false, use_poses: false}}   # nested TrainConfig keys
        eval_overrides: {}                                          # nested EnvConfig keys of the evaluation
        paper: {auc: 81.06, fcr: 84.56}                             # published, per cent

Paths in the file (``base``, ``eval.config``) are relative to the file's folder, and the config files
they name load as :func:`nbvtai.config.load_config` loads any (over their own ``base:`` files); paths inside
the configs keep their own rule (a TrainConfig's ``dataset`` is relative to the working directory).

The output folder holds ``experiment.json`` (the plan: every variant's resolved config and the evaluation
settings; a rerun with another plan is refused unless forced), ``variants/NAME/`` (the ``nbv train`` run
folder of each variant, with ``eval_<split>.json`` reports beside its checkpoints), and ``table.md``,
``table.json`` and ``coverage.png``, rewritten after every variant. A rerun skips finished work: a
variant whose run reached its budget is not trained again, one with a checkpoint resumes from it, and a
report made from the same checkpoint (by content), budget and evaluation settings is kept.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from nbvtai.config import (
    AtLeast,
    ConfigError,
    EnvConfig,
    TrainConfig,
    from_dict,
    load_config,
    load_named_config,
    merge,
    read_yaml,
    to_dict,
)

PLAN_FORMAT = "nbvtai-experiment/1"
"""The ``format`` entry of an experiment folder's ``experiment.json``."""
PLAN_FILE = "experiment.json"
"""The plan of an experiment, in its output folder."""
BUDGET_KEYS = ("total_timesteps", "checkpoint_every", "eval_every")
"""TrainConfig keys that ``budget`` sets: a run that differs from its plan only in these can continue."""


_VARIANT_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*")
"""A variant's name, which is also the name of its run folder."""


class ExperimentError(ValueError):
    """An experiment folder that holds another plan than the one asked for, or a variant name that is unknown."""


@dataclass
class EvalSettings:
    """How every variant's checkpoint is evaluated (the ``eval:`` entry of an experiment file)."""

    config: str | None = None
    """EnvConfig YAML of the evaluation, relative to the experiment file (None: the camera the policy trained with)."""
    views: Annotated[int, AtLeast(1)] = 30
    """T, views per episode including the fixed first one."""
    splits: tuple[str, ...] = ("val", "test")
    """Dataset splits evaluated, each a column pair of the table; the coverage plot shows the last one."""
    seeds: tuple[int, ...] = (0,)
    """Seeds; each gives one episode per scene."""
    scenes: Annotated[int, AtLeast(0)] = 0
    """Evaluate the first this many scenes of each split (0: all)."""
    num_envs: Annotated[int, AtLeast(1)] = 16
    """Scenes evaluated at once."""
    checkpoint: Literal["best", "last"] = "best"
    """'best': the run's best.safetensors (best AUC of its periodic evaluation on its eval_split); 'last': its
    last checkpoint."""


@dataclass
class PaperFigures:
    """A variant's published figures, in per cent as the paper prints them."""

    auc: float | None = None
    """Mean AUC of the coverage curve (per cent)."""
    fcr: float | None = None
    """Final coverage ratio (per cent)."""


@dataclass
class PaperSource:
    """Where an experiment's published figures come from."""

    source: str | None = None
    """The paper's table or figure, e.g. 'GenNBV supplement, Table 1'."""


@dataclass
class VariantSpec:
    """One entry of ``variants:``: overrides of the base training config and of the evaluation config."""

    overrides: dict[str, Any] = field(default_factory=dict)
    """Nested TrainConfig keys, applied to the base config."""
    eval_overrides: dict[str, Any] = field(default_factory=dict)
    """Nested EnvConfig keys, applied to the evaluation config (the policy's observation settings come from
    its training run whatever these say)."""
    paper: PaperFigures | None = None
    """The published figures of this variant."""


@dataclass
class ExperimentFile:
    """The top level of an experiment file."""

    base: str | None = None
    """The base TrainConfig YAML, relative to the experiment file (required)."""
    variants: dict[str, Any] = field(default_factory=dict)
    """Variant name -> :class:`VariantSpec` (at least one)."""
    eval: EvalSettings = field(default_factory=EvalSettings)
    """Evaluation settings."""
    paper: PaperSource | None = None
    """Where the published figures come from."""


@dataclass
class Variant:
    """A resolved variant: its training config (budget applied), evaluation config and published figures."""

    name: str
    config: TrainConfig
    eval_config: EnvConfig | None
    paper: PaperFigures | None


@dataclass
class Experiment:
    """A loaded experiment file with its variants resolved."""

    name: str
    """The file's stem (``ablation``)."""
    path: Path
    eval: EvalSettings
    variants: list[Variant]
    budget: int | None
    """The training budget every variant was scaled to (env steps), or None: the base config's own."""
    source: str | None

    def plan(self) -> dict[str, Any]:
        """What ``experiment.json`` records: everything that decides the results (not the file's path)."""
        settings = asdict(self.eval)
        settings.pop("config")  # its content is recorded per variant
        return {
            "format": PLAN_FORMAT,
            "budget": self.budget,
            "eval": plain_data(settings),
            "variants": {
                v.name: {
                    "train": to_dict(v.config),
                    "eval_config": None if v.eval_config is None else to_dict(v.eval_config),
                }
                for v in self.variants
            },
        }


def plain_data(value: Any) -> Any:
    """Tuples as lists, so that a plan compares equal to its JSON read back."""
    if isinstance(value, dict):
        return {key: plain_data(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [plain_data(item) for item in value]
    return value


def apply_budget(config: TrainConfig, budget: int) -> TrainConfig:
    """``config`` trained for ``budget`` env steps, checkpointing and evaluating at least once within it."""
    if budget < 1:
        raise ConfigError(f"the budget must be at least 1 env step, got {budget}")
    overrides = {"total_timesteps": budget, "checkpoint_every": min(config.checkpoint_every, budget)}
    if config.eval_every:
        overrides["eval_every"] = min(config.eval_every, budget)
    return merge(config, overrides, source="budget")


def load_experiment(
    path: str | Path,
    budget: int | None = None,
    base: str | Path | None = None,
    eval_config: str | Path | None = None,
    dataset: str | Path | None = None,
    splits: Sequence[str] | None = None,
) -> Experiment:
    """Load an experiment file strictly and resolve every variant's configs.

    Args:
        path: the experiment YAML.
        budget: train every variant for this many env steps (default: the base config's total_timesteps).
        base: a TrainConfig YAML to use instead of the file's ``base`` (e.g. the paper's settings on a GPU).
        eval_config: an EnvConfig YAML to use instead of the file's ``eval.config``.
        dataset: the dataset folder of every variant instead of the base config's.
        splits: the splits to evaluate instead of the file's ``eval.splits``.

    Raises:
        ConfigError: the file or a config it names is missing or malformed, a key is unknown, or an override
            does not fit the config; the message names the file and the key.
    """
    path = Path(path)
    data = read_yaml(path, what="experiment file")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: an experiment file is a mapping with the keys 'base' and 'variants'")
    spec = from_dict(ExperimentFile, data, source=str(path))
    if spec.base is None:
        raise ConfigError(f"{path}: key 'base' (the training config every variant starts from) is missing")
    if not spec.variants:
        raise ConfigError(f"{path}: key 'variants' lists no variant")
    settings = spec.eval
    if splits is not None:
        settings.splits = tuple(splits)
    if not settings.splits or len(set(settings.splits)) != len(settings.splits):
        raise ConfigError(f"{path}: key 'eval.splits' must name distinct splits, got {list(settings.splits)}")
    # The file's paths are relative to its folder, as a config file's base is (nbvtai.config); those given
    # instead of them (the command line's) are relative to the working directory.
    if base is not None:
        base_config = load_config(base, TrainConfig)
    else:
        base_config = load_named_config(spec.base, path, "base", TrainConfig)
    if dataset is not None:
        base_config.dataset = str(dataset)
    eval_base = None
    if eval_config is not None:
        settings.config = str(eval_config)
        eval_base = load_config(eval_config, EnvConfig)
    elif settings.config is not None:
        eval_base = load_named_config(settings.config, path, "eval.config", EnvConfig)
        settings.config = str(path.parent / settings.config)
    variants = []
    for name, entry in spec.variants.items():
        where = f"{path}: variant '{name}'"
        if not isinstance(name, str) or not _VARIANT_NAME.fullmatch(name):
            raise ConfigError(f"{where}: a variant's name is its run folder's: letters, digits, '_', '-' and '.', "
                              "not starting with '.'")  # fmt: skip
        variant = from_dict(VariantSpec, entry, source=where)
        config = merge(base_config, variant.overrides, source=f"{where} overrides")
        if budget is not None:
            config = apply_budget(config, budget)
        if variant.eval_overrides and eval_base is None:
            raise ConfigError(f"{where}: key 'eval_overrides' needs an evaluation config ('eval.config')")
        evaluated = (
            eval_base if eval_base is None else merge(eval_base, variant.eval_overrides, f"{where} eval_overrides")
        )
        variants.append(Variant(str(name), config, evaluated, variant.paper))
    source = spec.paper.source if spec.paper is not None else None
    return Experiment(path.stem, path, settings, variants, budget, source)


def select(experiment: Experiment, only: Sequence[str] | None) -> list[Variant]:
    """The variants named in ``only`` (all when None), in the file's order.

    Raises:
        ExperimentError: a name that is not a variant of the experiment.
    """
    if only is None:
        return list(experiment.variants)
    if not only:
        raise ExperimentError(f"{experiment.path}: no variant chosen")
    known = [v.name for v in experiment.variants]
    unknown = [name for name in only if name not in known]
    if unknown:
        raise ExperimentError(
            f"{experiment.path}: no variant {', '.join(map(repr, unknown))} (variants: {', '.join(known)})"
        )
    return [v for v in experiment.variants if v.name in only]
