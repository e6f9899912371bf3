"""Running an experiment (``nbv experiment``): every variant trained, evaluated on the file's splits and
tabulated beside the paper's figures, resumably. The file format and its loading are
:mod:`nbvtai.workflows.experiment_spec`.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from nbvtai.files import provenance, write_json_atomically, write_text_atomically
from nbvtai.reporting.tables import experiment_table, percent
from nbvtai.workflows.experiment_spec import (
    BUDGET_KEYS,
    PLAN_FILE,
    PLAN_FORMAT,
    EvalSettings,
    Experiment,
    ExperimentError,
    Variant,
    select,
)

if TYPE_CHECKING:
    from nbvtai.workflows.evaluate import EvalSpec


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
        # With train_sources the training scenes come from those (checked by training_scenes).
        training_split = set() if config.train_sources else {config.train_split}
        for split in {*training_split, config.eval_split, *settings.splits}:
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


def checkpoint_steps(run: Path) -> int | None:
    """Env steps of the run's last checkpoint (its training state's step count), or None before the first."""
    import json

    from nbvtai.workflows.run_state import LAST_STATE

    try:
        return int(json.loads((run / "checkpoints" / LAST_STATE).read_text(encoding="utf-8"))["num_timesteps"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def variant_status(experiment: Experiment, out: Path) -> list[dict[str, Any]]:
    """Where each variant of the experiment in ``out`` stands, read from its run folder; nothing is trained or
    evaluated. Per variant: ``steps``, its last checkpoint's env steps (None before the first), ``budget``,
    ``finished``, whether a training call reached the budget, ``auc``, per split, the mean AUC of its report
    (None where there is none), and ``current``, per split, whether that report is of the evaluation a run
    would make now (a report of another checkpoint, evaluation or nbvtai source is made again)."""
    from nbvtai.reporting.reports import read_report

    rows = []
    for variant in experiment.variants:
        run = out / "variants" / variant.name
        auc, current = {}, {}
        for split in experiment.eval.splits:
            try:
                report = read_report(report_path(run, split))
            except (OSError, ValueError):
                report = None
            ours = report is not None and report.get("policy") == variant.name
            auc[split] = _mean(report, "auc") if ours else None
            current[split] = ours and _is_current(report, variant, run, experiment.eval, split)
        completed = trained_steps(run)
        rows.append({
            "variant": variant.name,
            "steps": checkpoint_steps(run),
            "budget": variant.config.total_timesteps,
            "finished": completed is not None and completed >= variant.config.total_timesteps,
            "auc": auc,
            "current": current,
        })  # fmt: skip
    return rows


def train_variant(variant: Variant, run: Path, progress: bool = True) -> str:
    """Train a variant into its run folder unless it reached its budget; return what was done
    ('finished before', 'resumed' or 'trained')."""
    from nbvtai.workflows.run_state import LAST_CHECKPOINT
    from nbvtai.workflows.train import train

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
    from nbvtai.workflows.run_state import BEST_CHECKPOINT, LAST_CHECKPOINT

    return run / BEST_CHECKPOINT if settings.checkpoint == "best" else run / "checkpoints" / LAST_CHECKPOINT


def report_path(run: Path, split: str) -> Path:
    """Where a variant's report on ``split`` goes."""
    return run / f"eval_{split}.json"


def eval_spec(variant: Variant, run: Path, settings: EvalSettings, split: str) -> EvalSpec:
    """The evaluation of a variant's checkpoint on ``split`` that the experiment's ``eval:`` settings describe."""
    from nbvtai.data import Dataset
    from nbvtai.workflows.evaluate import EvalSpec

    scenes = Dataset(variant.config.dataset).scenes(split)
    if settings.scenes:
        scenes = scenes[: settings.scenes]
    return EvalSpec(
        dataset=variant.config.dataset, split=split, views=settings.views, checkpoint=_checkpoint(run, settings),
        seeds=tuple(settings.seeds), config=variant.eval_config, num_envs=settings.num_envs, scenes=tuple(scenes),
    )  # fmt: skip


def _is_current(report: dict[str, Any], variant: Variant, run: Path, settings: EvalSettings, split: str) -> bool:
    """Whether ``report``, read from the variant's run, is the variant's own and records the key of the evaluation
    the settings give now (its checkpoint's content among it: :attr:`nbvtai.workflows.evaluate.EvaluationPlan.key`)."""
    from nbvtai.workflows.evaluate import is_current, plan_evaluation

    if report.get("policy") != variant.name or not _checkpoint(run, settings).is_file():
        return False
    return is_current(report, plan_evaluation(eval_spec(variant, run, settings, split)))


def current_report(variant: Variant, run: Path, settings: EvalSettings, split: str) -> dict[str, Any] | None:
    """The variant's report on ``split`` if one exists and is current (:func:`_is_current`), else None."""
    from nbvtai.reporting.reports import read_report

    path = report_path(run, split)
    if not path.is_file():
        return None
    try:
        report = read_report(path)
    except ValueError:
        return None  # unreadable: redo it
    return report if _is_current(report, variant, run, settings, split) else None


def evaluate_variant(variant: Variant, run: Path, settings: EvalSettings, split: str) -> tuple[dict[str, Any], bool]:
    """The variant's report on ``split``: the one on disk when current, else a new one (written atomically).
    Returns the report and whether it was made now."""
    from nbvtai.reporting.reports import write_report
    from nbvtai.workflows.evaluate import plan_evaluation, run_plan

    report = current_report(variant, run, settings, split)
    if report is not None:
        return report, False
    if not _checkpoint(run, settings).is_file():
        raise FileNotFoundError(f"{_checkpoint(run, settings)}: the variant's run has no such checkpoint")
    report = run_plan(plan_evaluation(eval_spec(variant, run, settings, split)))
    report["policy"] = variant.name
    write_report(report, report_path(run, split))
    return report, True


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


def write_outputs(experiment: Experiment, out: Path) -> dict[str, Any]:
    """Write ``table.md``, ``table.json`` (the table's data and its provenance, :func:`nbvtai.files.provenance`)
    and (once a variant is evaluated) ``coverage.png`` (on the last split), atomically; return the table's data."""
    from nbvtai.reporting.plotting import plot_coverage

    data = table_data(experiment, out)
    write_json_atomically(out / "table.json", data | {"provenance": provenance()})
    write_text_atomically(out / "table.md", experiment_table(data))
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
        yield f"  {split}: AUC {percent(auc)} %, FCR {percent(fcr)} %" + ("" if made else " (evaluated before)")
