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

Paths in the file (``base``, ``eval.config``) are relative to the file's folder; paths inside the
configs keep their own rule (a TrainConfig's ``dataset`` is relative to the working directory).

The output folder holds ``experiment.json`` (the plan: every variant's resolved config and the evaluation
settings; a rerun with another plan is refused unless forced), ``variants/NAME/`` (the ``nbv train`` run
folder of each variant, with ``eval_<split>.json`` reports beside its checkpoints), and ``table.md``,
``table.json`` and ``coverage.png``, rewritten after every variant. A rerun skips finished work: a
variant whose run reached its budget is not trained again, one with a checkpoint resumes from it, and a
report made from the same checkpoint (by content), budget and evaluation settings is kept.
"""

from __future__ import annotations

import math
import re
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml

from nbvtai.config import AtLeast, ConfigError, EnvConfig, TrainConfig, from_dict, load_config, merge, to_dict
from nbvtai.files import file_sha256, write_json_atomically, write_text_atomically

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
            "eval": _plain(settings),
            "variants": {
                v.name: {
                    "train": to_dict(v.config),
                    "eval_config": None if v.eval_config is None else to_dict(v.eval_config),
                }
                for v in self.variants
            },
        }


def _plain(value: Any) -> Any:
    """Tuples as lists, so that a plan compares equal to its JSON read back."""
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    return value


def apply_budget(config: TrainConfig, budget: int) -> TrainConfig:
    """``config`` trained for ``budget`` env steps, checkpointing and evaluating at least once within it."""
    if budget < 1:
        raise ConfigError(f"the budget must be at least 1 env step, got {budget}")
    overrides = {"total_timesteps": budget, "checkpoint_every": min(config.checkpoint_every, budget)}
    if config.eval_every:
        overrides["eval_every"] = min(config.eval_every, budget)
    return merge(config, overrides, source="budget")


def _load_named(path: Path | str, cls: type, where: str) -> Any:
    """A config file the experiment file names, its errors prefixed with the naming file and key."""
    try:
        return load_config(path, cls)
    except ConfigError as error:
        raise ConfigError(f"{where}: {error}") from error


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
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ConfigError(f"{path}: cannot read experiment file ({error.strerror or error})") from error
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML ({error})") from error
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
    folder = path.parent
    base_config = _load_named(
        Path(base) if base is not None else folder / spec.base, TrainConfig, f"{path}: key 'base'"
    )
    if dataset is not None:
        base_config.dataset = str(dataset)
    if eval_config is not None:
        settings.config = str(eval_config)
    elif settings.config is not None:
        settings.config = str(folder / settings.config)
    eval_base = (
        None if settings.config is None else _load_named(settings.config, EnvConfig, f"{path}: key 'eval.config'")
    )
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


def check_data(variants: Sequence[Variant], settings: EvalSettings) -> None:
    """Check, before anything trains, that every dataset holds the splits and scenes the variants need.

    Raises:
        DatasetError: a dataset folder or split is missing.
        ValueError: a variant asks for more training scenes than its split has.
    """
    from nbvtai.data import Dataset
    from nbvtai.workflows.train import training_scenes

    for variant in variants:
        config = variant.config
        data = Dataset(config.dataset)
        for split in {config.train_split, config.eval_split, *settings.splits}:
            data.scenes(split)
        training_scenes(config)


def _first_difference(old: Any, new: Any, key: str = "") -> str | None:
    """The dotted key of the first place where two plain config trees differ, with both values."""
    if isinstance(old, dict) and isinstance(new, dict):
        for name in sorted(set(old) | set(new)):
            found = _first_difference(old.get(name), new.get(name), f"{key}.{name}" if key else name)
            if found is not None:
                return found
        return None
    return None if old == new else f"{key or 'value'}: {old!r} -> {new!r}"


def _only_budget_differs(old: dict[str, Any], new: dict[str, Any]) -> bool:
    """Whether two recorded variant entries differ at most in their training budget."""

    def without_budget(entry: dict[str, Any]) -> dict[str, Any]:
        return {**entry, "train": {k: v for k, v in entry["train"].items() if k not in BUDGET_KEYS}}

    return without_budget(old) == without_budget(new)


def prepare_folder(experiment: Experiment, out: Path, force: bool = False) -> None:
    """Record the experiment's plan in ``out/experiment.json``, or check it against the one recorded there.

    A folder planned differently (another file, budget, base or evaluation) is refused unless ``force``:
    then the variants whose training settings changed lose their run folders and train afresh, those
    whose budget alone changed continue from their checkpoints, and every report is redone that was made
    with other evaluation settings.

    Raises:
        ExperimentError: the recorded plan differs and ``force`` is off; the message says where.
    """
    plan = experiment.plan()
    recorded_path = out / PLAN_FILE
    if recorded_path.is_file():
        import json

        try:
            recorded = json.loads(recorded_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as error:
            raise ExperimentError(
                f"{recorded_path}: not a readable plan ({error.msg}); choose another --out"
            ) from error
        if not isinstance(recorded, dict) or recorded.get("format") != PLAN_FORMAT:
            raise ExperimentError(f"{recorded_path}: not an experiment plan of this version; choose another --out")
        changes = []
        if recorded.get("eval") != plan["eval"]:
            changes.append(f"evaluation ({_first_difference(recorded.get('eval'), plan['eval'])})")
        budget_changed = recorded.get("budget") != plan["budget"]
        if budget_changed:
            changes.append(f"budget ({recorded.get('budget')} -> {plan['budget']} env steps)")
        changed = {}
        for name, entry in plan["variants"].items():
            old = recorded.get("variants", {}).get(name)
            if old is not None and old != entry:
                changed[name] = old
                if not (budget_changed and _only_budget_differs(old, entry)):
                    changes.append(f"variant '{name}' ({_first_difference(old, entry)})")
        if changes and not force:
            raise ExperimentError(
                f"{out}: holds an experiment planned differently: {'; '.join(changes)}. Pass --force to retrain "
                "what changed, or choose another --out"
            )
        for name, old in changed.items():
            if not _only_budget_differs(old, plan["variants"][name]):
                shutil.rmtree(out / "variants" / name, ignore_errors=True)
        # Variants of the recorded plan that this file leaves out stay recorded, so that their folders stay guarded.
        plan["variants"] = {**recorded.get("variants", {}), **plan["variants"]}
    write_json_atomically(recorded_path, plan)


def _summary(run: Path) -> dict[str, Any] | None:
    """The run's summary.yaml (written when a training call ends), or None."""
    path = run / "summary.yaml"
    if not path.is_file():
        return None
    summary = yaml.safe_load(path.read_text(encoding="utf-8"))
    return summary if isinstance(summary, dict) else None


def trained_steps(run: Path) -> int | None:
    """Env steps of the run's last completed training call, or None when none completed."""
    summary = _summary(run)
    return None if summary is None else int(summary["steps"])


def train_variant(variant: Variant, run: Path, progress: bool = True) -> str:
    """Train a variant into its run folder unless it reached its budget; return what was done
    ('finished before', 'resumed' or 'trained')."""
    from nbvtai.workflows.train import LAST_CHECKPOINT, train

    steps = trained_steps(run)
    if steps is not None and steps >= variant.config.total_timesteps:
        return "finished before"
    if (run / "checkpoints" / LAST_CHECKPOINT).is_file():
        train(variant.config, run, resume=True, progress=progress)
        return "resumed"
    # No checkpoint: nothing to resume (a run killed before its first one); what it left would mix with the new run.
    shutil.rmtree(run, ignore_errors=True)
    train(variant.config, run, progress=progress)
    return "trained"


def _checkpoint(run: Path, settings: EvalSettings) -> Path:
    """The checkpoint of a run that the settings evaluate."""
    from nbvtai.workflows.train import BEST_CHECKPOINT, LAST_CHECKPOINT

    return run / BEST_CHECKPOINT if settings.checkpoint == "best" else run / "checkpoints" / LAST_CHECKPOINT


def report_path(run: Path, split: str) -> Path:
    """Where a variant's report on ``split`` goes."""
    return run / f"eval_{split}.json"


def _report_key(variant: Variant, run: Path, settings: EvalSettings, split: str) -> dict[str, Any] | None:
    """What a variant's report on ``split`` is made from; a report recording another key is redone.
    None while the run has no checkpoint to evaluate."""
    checkpoint = _checkpoint(run, settings)
    if not checkpoint.is_file():
        return None
    chosen = asdict(settings)
    chosen.pop("config")
    return _plain({
        "variant": variant.name,
        "split": split,
        "checkpoint": checkpoint.name,
        "checkpoint_sha256": file_sha256(checkpoint),
        "budget": variant.config.total_timesteps,
        "trained_steps": trained_steps(run),
        "eval": chosen,
        "eval_config": None if variant.eval_config is None else to_dict(variant.eval_config),
    })  # fmt: skip


def current_report(variant: Variant, run: Path, settings: EvalSettings, split: str) -> dict[str, Any] | None:
    """The variant's report on ``split`` if one exists and was made from its present checkpoint and settings."""
    from nbvtai.reporting.reports import read_report

    path = report_path(run, split)
    key = _report_key(variant, run, settings, split)
    if key is None or not path.is_file():
        return None
    try:
        report = read_report(path)
    except ValueError:
        return None  # unreadable: redo it
    return report if report.get("experiment") == key else None


def evaluate_variant(variant: Variant, run: Path, settings: EvalSettings, split: str) -> tuple[dict[str, Any], bool]:
    """The variant's report on ``split``: the one on disk when current, else a new one (written atomically).
    Returns the report and whether it was made now."""
    from nbvtai.data import Dataset
    from nbvtai.reporting.reports import write_report
    from nbvtai.workflows.evaluate import evaluate

    report = current_report(variant, run, settings, split)
    if report is not None:
        return report, False
    key = _report_key(variant, run, settings, split)
    if key is None:
        raise FileNotFoundError(f"{_checkpoint(run, settings)}: the variant's run has no such checkpoint")
    scenes = Dataset(variant.config.dataset).scenes(split)
    if settings.scenes:
        scenes = scenes[: settings.scenes]
    report = evaluate(
        "",
        variant.config.dataset,
        split=split,
        views=settings.views,
        seeds=settings.seeds,
        config=variant.eval_config,
        num_envs=settings.num_envs,
        checkpoint=_checkpoint(run, settings),
        scenes=scenes,
    )
    report["policy"] = variant.name
    report["experiment"] = key
    write_report(report, report_path(run, split))
    return report, True


def _percent(fraction: float | None) -> str:
    """A fraction in per cent with two decimals, or 'n/a' where there is none."""
    return "n/a" if fraction is None or math.isnan(fraction) else f"{100.0 * fraction:.2f}"


def _mean(report: dict[str, Any], metric: str) -> float | None:
    mean = report["summary"][metric].get("mean")
    return None if mean is None else float(mean)


def table_data(experiment: Experiment, out: Path) -> dict[str, Any]:
    """The rows of the experiment's table: one per variant whose reports on every split are current.

    Metrics are fractions, as in the reports (the published figures too, converted from per cent).
    """
    settings = experiment.eval
    rows = []
    for variant in experiment.variants:
        run = out / "variants" / variant.name
        reports = [current_report(variant, run, settings, split) for split in settings.splits]
        if any(report is None for report in reports):
            continue
        paper = None
        if variant.paper is not None:
            paper = {key: None if value is None else value / 100.0 for key, value in asdict(variant.paper).items()}
        rows.append({
            "variant": variant.name,
            "steps": trained_steps(run),
            "auc": {split: _mean(r, "auc") for split, r in zip(settings.splits, reports)},
            "final_coverage": {split: _mean(r, "final_coverage") for split, r in zip(settings.splits, reports)},
            "paper": paper,
        })  # fmt: skip
    selection = experiment.variants[0].config.eval_split
    return {
        "experiment": experiment.name,
        "file": str(experiment.path),
        "source": experiment.source,
        "budget": experiment.budget,
        "splits": list(settings.splits),
        "views": settings.views,
        "seeds": list(settings.seeds),
        "scenes": settings.scenes,
        "checkpoint": settings.checkpoint,
        "checkpoint_selected_on": selection if settings.checkpoint == "best" else None,
        "variants_planned": len(experiment.variants),
        "rows": rows,
    }


def table_markdown(data: dict[str, Any]) -> str:
    """The markdown table of :func:`table_data`: a header line with the settings, then one row per variant
    (AUC and FCR in per cent for each split, the trained steps, the published figures where the file has them)."""
    splits = data["splits"]
    with_paper = any(row["paper"] for row in data["rows"])
    budget = f"{data['budget']} env steps per variant" if data["budget"] is not None else "the base config's budget"
    if data["checkpoint"] == "best":
        chosen = f"best.safetensors (best AUC on `{data['checkpoint_selected_on']}` during training)"
        selected = data["checkpoint_selected_on"]
        # Only a split of its own (the first of several, a validation split) leaves the others unbiased.
        if selected in splits and (len(splits) == 1 or selected != splits[0]):
            chosen += f"; the `{selected}` columns chose it, so they are biased upwards"
    else:
        chosen = "the last checkpoint"
    scenes = f"the first {data['scenes']}" if data["scenes"] else "all"
    lines = [
        f"# Experiment `{data['experiment']}`" + (f": {data['source']}" if data["source"] else ""),
        "",
        f"Budget: {budget}; checkpoint: {chosen}; evaluation: T = {data['views']} views, seeds "
        f"{', '.join(map(str, data['seeds']))}, {scenes} scenes of each split; "
        f"{len(data['rows'])} of {data['variants_planned']} variants finished.",
        "",
    ]
    header = ["variant"] + [f"{split} {metric} %" for split in splits for metric in ("AUC", "FCR")] + ["steps"]
    if with_paper:
        header += ["paper AUC %", "paper FCR %"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in data["rows"]:
        cells = [row["variant"]]
        for split in splits:
            for metric in ("auc", "final_coverage"):
                cells.append(_percent(row[metric][split]))
        cells.append(str(row["steps"]))
        if with_paper:
            paper = row["paper"] or {}
            for metric in ("auc", "fcr"):
                cells.append(_percent(paper.get(metric)))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def is_table_data(data: Any) -> bool:
    """Whether ``data`` (parsed JSON) is an experiment's ``table.json`` (:func:`table_data`), not a report."""
    return isinstance(data, dict) and {"experiment", "splits", "rows"} <= set(data)


def readme_section(data: dict[str, Any]) -> str:
    """:func:`table_markdown` of an experiment's ``table.json`` without its title line: the settings line and
    the table, for a README section (``nbv table runs/NAME/table.json --readme README.md --section NAME``)."""
    lines = table_markdown(data).splitlines()
    return "\n".join(lines[2:])


def write_outputs(experiment: Experiment, out: Path) -> dict[str, Any]:
    """Write ``table.md``, ``table.json`` and (once a variant is evaluated) ``coverage.png`` (on the last
    split), atomically; return the table's data."""
    from nbvtai.reporting.plotting import plot_coverage

    data = table_data(experiment, out)
    write_json_atomically(out / "table.json", data)
    write_text_atomically(out / "table.md", table_markdown(data))
    split = experiment.eval.splits[-1]
    finished = {row["variant"] for row in data["rows"]}
    reports = [
        current_report(v, out / "variants" / v.name, experiment.eval, split)
        for v in experiment.variants
        if v.name in finished
    ]
    if reports:
        plot_coverage(reports, out / "coverage.png", title=f"{experiment.name}: coverage on {split}")
    return data


def run_experiment(
    experiment: Experiment,
    out: str | Path,
    only: Sequence[str] | None = None,
    force: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Train, evaluate and tabulate the experiment's variants (those in ``only``, else all) into ``out``.

    Everything is checked before the first variant trains (the plan against ``out/experiment.json``, the
    datasets' splits and scenes); finished work is skipped (see the module's docstring). The tables and
    the plot are rewritten after every variant. Returns the table's data.
    """
    out = Path(out)
    chosen = plan_run(experiment, out, only, force)
    for k, variant in enumerate(chosen, start=1):
        log(f"variant {k}/{len(chosen)}: {variant.name} ({variant.config.total_timesteps} env steps)")
        for line in run_variant(variant, out, experiment.eval, progress):
            log(line)
        data = write_outputs(experiment, out)
    return data


def plan_run(experiment: Experiment, out: Path, only: Sequence[str] | None, force: bool) -> list[Variant]:
    """The variants to run (those in ``only``, else all), after checking the datasets and ``out``'s plan."""
    chosen = select(experiment, only)
    check_data(chosen, experiment.eval)
    prepare_folder(experiment, out, force=force)
    return chosen


def run_variant(variant: Variant, out: Path, settings: EvalSettings, progress: bool = True) -> Iterator[str]:
    """Train one variant into ``out/variants/NAME`` (or skip or resume it) and evaluate it on every split,
    yielding a log line after each part."""
    run = out / "variants" / variant.name
    done = train_variant(variant, run, progress=progress)
    yield f"  training {done}: {trained_steps(run)} env steps"
    for split in settings.splits:
        report, made = evaluate_variant(variant, run, settings, split)
        auc, fcr = _mean(report, "auc"), _mean(report, "final_coverage")
        yield f"  {split}: AUC {_percent(auc)} %, FCR {_percent(fcr)} %" + ("" if made else " (evaluated before)")
