"""Preprocessing, evaluation and experiments on a Ray cluster (``--ray ADDRESS``), with the outputs of one machine.

Ray is an optional dependency (``pip install nbvtai[ray]``) imported only inside these functions, so nothing
else in nbvtai loads it. What travels between the driver and the workers is plain data: scene jobs, parameters,
config dataclasses, paths, file bytes and episode metrics; never an env or a Taichi field (neither pickles).

- Preprocessing (:class:`RayScenes`): one Ray task per scene. The task builds the scene in a temporary folder
  of its own worker and returns the scene's files through Ray's object store; the driver writes them into the
  dataset folder with the atomic writer, ``meta.json`` last, so a scene is complete on the driver's disk exactly
  as in a local run, the manifest is the local one, and a restarted driver skips every scene written before.
  Inputs are read by the worker from the job's path: a mesh file must be at that path on every node (a shared
  filesystem); procedural houses need no input file.
- Evaluation (:class:`RayBatches`): Ray actors, each with its own Taichi runtime (initialised once, on
  ``cuda`` when the actor holds a GPU, else on the CPU) and its own env, evaluate the batches of
  :func:`nbvtai.workflows.evaluate.evaluation_batches`, the batches of the local run with its seeds; the driver
  joins the episodes in the local order, so the report is the local report. With a journal folder, finished batches are
  kept as they arrive, and a restarted driver runs only the missing ones
  (:class:`nbvtai.workflows.journal.EvaluationJournal`, as a local run keeps them).
- Experiments (:func:`run_experiment_on_ray`): each variant one Ray task (one GPU each where the cluster has
  GPUs) that trains and evaluates it into its run folder, which must be on a filesystem the driver shares;
  the driver rewrites the table as the variants finish.

Faults: a task whose worker dies is run again by Ray (:data:`TASK_RETRIES` times; an actor is restarted and
its batch retried); a scene that fails for its own reasons is listed as failed, as in a local run. The temporary
folder of a scene worker killed before its cleanup is removed by the next scene task on its node
(:func:`remove_orphaned_scene_folders`). A CPU actor's Taichi and torch use the CPUs Ray gives it
(:func:`use_assigned_cpus`), not one thread per core of the node each.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nbvtai.data.inputs import SceneJob
from nbvtai.data.params import ARRAY_FILES, SCENE_FILES, PreprocessParams
from nbvtai.data.scene import SceneResult, process_scene, remove_leftovers, skip_or_hash
from nbvtai.files import write_atomically, write_json_atomically
from nbvtai.workflows.journal import EvaluationJournal, join_batches

if TYPE_CHECKING:
    from nbvtai.workflows.evaluate import EvalSpec, EvaluationPlan
    from nbvtai.workflows.experiment_spec import EvalSettings, Experiment, Variant

ADDRESS_HELP = (
    "Run on Ray: 'auto' joins the running cluster (ray start --head), 'local' starts one in this process, "
    "or a cluster address (HOST:6379, ray://HOST:10001)."
)
"""The help of every command's ``--ray`` option."""
TASK_RETRIES = 3
"""Times Ray runs a task (or an actor's call) again after its worker process died."""
TASKS_IN_FLIGHT_PER_CPU = 2
"""Scene tasks submitted ahead per cluster CPU: enough to keep every CPU busy, few enough that the results
waiting for the driver stay small in the object store."""


class ScaleOutError(ValueError):
    """Ray is not installed, or the cluster cannot be reached; the message says what to do."""


def connect(address: str) -> dict[str, float]:
    """Connect this process to Ray once (``auto``, ``local`` or an address) and return the cluster's resources.

    A process already connected (``ray.init`` called before, e.g. by a test) keeps its connection.

    Raises:
        ScaleOutError: Ray is not installed, or no cluster answers at ``address``.
    """
    try:
        import ray
    except ImportError as error:
        raise ScaleOutError("--ray needs Ray: pip install 'nbvtai[ray]'") from error

    if not ray.is_initialized():
        try:
            if address == "local":  # a new cluster, never one that ray.init() would find running
                ray.init(address="local", include_dashboard=False)
            else:
                _check_reachable(address)
                ray.init(address=address)
        except ConnectionError as error:
            raise ScaleOutError(
                f"no Ray cluster at {address!r} ({error}); start one with `ray start --head`, or use --ray local"
            ) from error
    return {k: float(v) for k, v in ray.cluster_resources().items()}


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Raise ConnectionError unless the cluster's head answers at ``address`` (``auto``: the one ``ray start``
    recorded on this machine) within ``timeout_s``: ``ray.init`` waits minutes for a head that is not there."""
    import socket

    if address.startswith("ray://"):
        return  # Ray Client: ray.init gives up by itself
    try:
        from ray._private.services import canonicalize_bootstrap_address
    except ImportError:  # the resolver moved in another Ray version: leave the waiting to ray.init
        return
    resolved = canonicalize_bootstrap_address(address)  # raises ConnectionError when `auto` finds no cluster
    if resolved is None:
        return
    host, _, port = resolved.rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except (OSError, ValueError) as error:
        raise ConnectionError(f"nothing answers at {resolved}: {error}") from error


def _cluster_count(resource: str) -> int:
    import ray

    return int(ray.cluster_resources().get(resource, 0))


# Preprocessing ------------------------------------------------------------------------------------------------


SCENE_FOLDER_PREFIX = "nbvtai-scene-"
"""The start of a scene task's temporary folder's name, followed by its worker's process id and a dash."""


def _process_exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)  # signal 0: only asks whether the process is there
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's
        return True
    return True


def remove_orphaned_scene_folders(parent: str | Path | None = None) -> list[Path]:
    """Remove the temporary scene folders of workers that are gone (killed before their cleanup ran, e.g. by
    SIGKILL) from ``parent`` (default: the system's temporary folder), and return them. A folder is a worker's
    by its name (:data:`SCENE_FOLDER_PREFIX`, the worker's pid, a dash); a worker still running keeps its own."""
    removed = []
    for folder in Path(parent or tempfile.gettempdir()).glob(f"{SCENE_FOLDER_PREFIX}*-*"):
        pid = folder.name[len(SCENE_FOLDER_PREFIX) :].split("-", 1)[0]
        if pid.isdigit() and not _process_exists(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def preprocess_scene(job: SceneJob, params: PreprocessParams) -> tuple[SceneResult, dict[str, bytes] | None]:
    """The Ray task of one scene: build it in a temporary folder and return its result and its files' bytes
    (None unless it was built). The folders that killed workers left on this node go first."""
    remove_orphaned_scene_folders()
    with tempfile.TemporaryDirectory(prefix=f"{SCENE_FOLDER_PREFIX}{os.getpid()}-") as tmp:
        result = process_scene(job, tmp, params)
        if result.status != "done":
            return result, None
        folder = Path(tmp) / job.name
        return result, {name: (folder / name).read_bytes() for name in SCENE_FILES}


def write_scene_files(scene_dir: Path, files: dict[str, bytes]) -> None:
    """Write a scene built elsewhere into ``scene_dir`` as :func:`process_scene` writes one: ``meta.json`` removed
    first and written last, every file atomically; ``meta.json`` records the array files as written here.

    The arrays' hashes are the worker's (these are its bytes); only size and mtime are this disk's. Hashing
    again here would cost the driver, which writes every scene of a job, more than the write itself.
    """
    scene_dir.mkdir(parents=True, exist_ok=True)
    remove_leftovers(scene_dir)
    meta = json.loads(files["meta.json"])
    for name in ARRAY_FILES:
        path = write_atomically(scene_dir / name, lambda tmp, data=files[name]: tmp.write_bytes(data))
        stat = path.stat()
        meta["arrays"][name] = {**meta["arrays"][name], "bytes": stat.st_size, "mtime_ns": stat.st_mtime_ns}
    write_json_atomically(scene_dir / "meta.json", meta)


class RayScenes:
    """A :data:`nbvtai.data.pipeline.SceneRunner` on the connected Ray cluster: one task per scene that is not
    complete in the dataset folder; the driver writes each scene as its task finishes."""

    def __init__(self, in_flight: int | None = None) -> None:
        self.in_flight = in_flight
        """Tasks submitted ahead (default :data:`TASKS_IN_FLIGHT_PER_CPU` per cluster CPU)."""

    def __call__(self, jobs: Sequence[SceneJob], out: Path, params: PreprocessParams) -> Iterator[SceneResult]:
        import ray

        task = ray.remote(num_cpus=1, max_retries=TASK_RETRIES)(preprocess_scene)
        todo = []
        for job in jobs:
            finished, _ = skip_or_hash(job, out, params)
            if finished is not None and finished.status == "skipped":
                yield finished  # complete here (an earlier version's meta.json completed)
            else:
                todo.append(job)  # to build, or unreadable here: the task says why, as a failed scene
        limit = self.in_flight or max(2, TASKS_IN_FLIGHT_PER_CPU * _cluster_count("CPU"))
        pending: dict[Any, SceneJob] = {}
        try:
            while todo or pending:
                while todo and len(pending) < limit:
                    job = todo.pop(0)
                    pending[task.remote(job, params)] = job
                (ref,), _ = ray.wait(list(pending), num_returns=1)
                job = pending.pop(ref)
                try:
                    result, files = ray.get(ref)
                except ray.exceptions.RayError as error:  # its worker died more often than Ray retries
                    reason = f"{job.source}: the Ray task failed ({type(error).__name__}, {TASK_RETRIES} retries)"
                    result, files = SceneResult(job.name, job.split, job.source, "failed", reason), None
                if files is not None:
                    write_scene_files(out / job.name, files)
                yield result
        finally:
            for ref in pending:  # closed early (strict): the other scenes stop
                ray.cancel(ref, force=True)


# Evaluation ---------------------------------------------------------------------------------------------------


def use_assigned_cpus() -> int | None:
    """In a Ray worker: limit torch's threads to the CPUs Ray assigned it and return their count (for Taichi's,
    ``nbvtai.backend.init(cpu_threads=...)``), or None for a worker assigned no whole CPU (a GPU actor)."""
    import ray
    import torch

    cpus = int(ray.get_runtime_context().get_assigned_resources().get("CPU", 0))
    if cpus < 1:
        return None
    torch.set_num_threads(cpus)
    return cpus


class EvaluationWorker:
    """A Ray actor's state: its own Taichi runtime, the evaluation's plan and one env, built once."""

    def __init__(self, spec: EvalSpec) -> None:
        import ray

        from nbvtai import backend
        from nbvtai.config import merge
        from nbvtai.workflows.evaluate import plan_env, plan_evaluation

        arch = "cuda" if ray.get_gpu_ids() else "cpu"
        # Taichi and torch would each start one thread per core of the node, for every actor on it.
        backend.init(arch, cpu_threads=use_assigned_cpus())
        self.plan = plan_evaluation(spec)
        self.env = plan_env(self.plan, merge(self.plan.env_config, {"arch": arch}))

    def run(self, batch: tuple[int, int]) -> tuple[list, dict[str, Any]]:
        """The episodes and facts of one ``(seed, start)`` batch."""
        from nbvtai.workflows.evaluate import run_plan_batches

        return run_plan_batches(self.plan, [batch], self.env)


class RayBatches:
    """A :data:`nbvtai.workflows.evaluate.BatchRunner` on Ray actors of the connected cluster: ``workers`` actors
    (default: one per GPU, else one per CPU, at most one per batch), each given the next batch when free.

    With ``journal`` (a folder), each finished batch is kept there as it arrives and a rerun of the same
    evaluation runs only the missing ones (:class:`EvaluationJournal`). The dataset folder and the checkpoint
    must be at the same paths on every node (a shared filesystem).
    """

    def __init__(self, workers: int | None = None, journal: Path | None = None) -> None:
        self.workers = workers
        self.journal = journal

    def __call__(
        self, plan: EvaluationPlan, batches: Sequence[tuple[int, int]], on_batch: Callable[[int], None] | None = None
    ) -> tuple[list, dict[str, Any]]:
        import ray

        from nbvtai.config import resolve_config

        spec = plan.spec
        if not isinstance(spec.policy, str):
            raise ValueError("an evaluation on Ray names its policy (a baseline's name or a checkpoint)")
        # The actors open the paths themselves; a config file is read here once and travels as its dataclass.
        shared = dataclasses.replace(
            spec,
            dataset=str(Path(spec.dataset).resolve()),
            config=None if spec.config is None else resolve_config(spec.config),
            checkpoint=None if spec.checkpoint is None else str(Path(spec.checkpoint).resolve()),
        )
        journal = None if self.journal is None else EvaluationJournal(self.journal, plan.key)
        results = {} if journal is None else journal.stored(batches, on_batch)
        queue = [k for k in range(len(batches)) if k not in results]
        gpus = _cluster_count("GPU")
        count = min(self.workers or gpus or max(1, _cluster_count("CPU")), max(1, len(queue)))
        actor = ray.remote(
            num_cpus=0 if gpus else 1,
            num_gpus=1 if gpus else 0,
            max_restarts=TASK_RETRIES,
            max_task_retries=TASK_RETRIES,
        )(EvaluationWorker)
        actors = [actor.remote(shared) for _ in range(count)] if queue else []
        running: dict[Any, tuple[int, Any]] = {}

        def give(worker: Any) -> None:
            if queue:
                k = queue.pop(0)
                running[worker.run.remote(batches[k])] = (k, worker)

        for worker in actors:
            give(worker)
        try:
            while running:
                (ref,), _ = ray.wait(list(running), num_returns=1)
                k, worker = running.pop(ref)
                results[k] = ray.get(ref)
                if journal is not None:
                    journal.save(batches[k], results[k])
                if on_batch is not None:
                    on_batch(len(results[k][0]))
                give(worker)
        finally:
            for worker in actors:
                ray.kill(worker)
        return join_batches([results[k] for k in range(len(batches))])  # the local order


# Experiments --------------------------------------------------------------------------------------------------


def variant_task(variant: Variant, out: Path, settings: EvalSettings) -> list[str]:
    """The Ray task of one variant: train and evaluate it into ``out/variants/NAME``; its log lines."""
    from nbvtai.workflows.experiment import run_variant

    return list(run_variant(variant, out, settings, progress=False))


def run_experiment_on_ray(
    experiment: Experiment,
    out: str | Path,
    only: Sequence[str] | None = None,
    force: bool = False,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """:func:`nbvtai.workflows.experiment.run_experiment` with every variant a Ray task (one GPU each where the
    cluster has GPUs, else one CPU), all submitted at once; the table and the plot are rewritten as each variant
    finishes.

    ``out`` must be on a filesystem every node shares (the variants write their run folders there). A variant
    whose worker dies is run again and resumes from its last checkpoint.
    """
    import ray

    from nbvtai.workflows.experiment import plan_run, write_outputs

    out = Path(out).resolve()
    chosen = plan_run(experiment, out, only, force)
    gpus = _cluster_count("GPU")
    # max_calls=1: a fresh worker process per variant, so that no Taichi runtime or torch state carries over.
    task = ray.remote(num_cpus=0 if gpus else 1, num_gpus=1 if gpus else 0, max_retries=TASK_RETRIES, max_calls=1)(
        variant_task
    )
    pending = {task.remote(variant, out, experiment.eval): variant for variant in chosen}
    log(f"{len(chosen)} variants submitted to Ray ({gpus} GPUs, {_cluster_count('CPU')} CPUs)")
    data: dict[str, Any] = {}
    try:
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            variant = pending.pop(ref)
            lines = ray.get(ref)
            log(f"variant {len(chosen) - len(pending)}/{len(chosen)} finished: {variant.name}")
            for line in lines:
                log(line)
            data = write_outputs(experiment, out)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
    return data
