"""Work kept across an interruption: the journal of an evaluation's finished batches, and SIGTERM as an interrupt.

``nbv eval`` keeps each finished batch in a journal folder beside its report (``OUT.batches/``), here
(:class:`nbvtai.workflows.evaluate.LocalBatches`) as on Ray actors (``nbvtai.workflows.scale_out.RayBatches``);
a rerun of the same evaluation runs only the batches that are missing and writes the report of an uninterrupted
run. :func:`terminate_as_interrupt` makes a SIGTERM end a command as Ctrl-C does, through Python's own exit
path, so that an atomic write in progress removes its temporary and the files written before stay whole;
:func:`interrupts_deferred` holds both signals back while files that belong together are written (a training
checkpoint and its resume state).
"""

from __future__ import annotations

import contextlib
import json
import signal
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from nbvtai.files import write_json_atomically, write_text_atomically
from nbvtai.metrics import EpisodeMetrics

JOURNAL_PLAN = "plan.json"
"""The file of an evaluation journal that says which evaluation its batches belong to."""

BatchResult = tuple[list[EpisodeMetrics], dict[str, Any]]
"""A batch's episodes and facts (per fact, per scene), as :func:`nbvtai.workflows.evaluate.run_episodes` returns."""


class JournalError(ValueError):
    """A journal folder holds the batches of another evaluation."""


class EvaluationJournal:
    """A folder of an evaluation's finished batches (one JSON file each), so that a rerun runs only the batches
    that are missing. ``plan.json`` holds the evaluation's key; a folder of another evaluation is refused."""

    def __init__(self, folder: Path, key: dict[str, Any]) -> None:
        self.folder = Path(folder)
        plan = self.folder / JOURNAL_PLAN
        if plan.is_file():
            if json.loads(plan.read_text()) != json.loads(json.dumps(key)):
                raise JournalError(
                    f"{self.folder}: holds the batches of another evaluation (policy, dataset, seeds or config "
                    "differ); delete it or choose another --out"
                )
        else:
            self.folder.mkdir(parents=True, exist_ok=True)
            write_json_atomically(plan, key)

    def _path(self, batch: tuple[int, int]) -> Path:
        return self.folder / f"batch_seed{batch[0]}_scene{batch[1]}.json"

    def load(self, batch: tuple[int, int]) -> BatchResult | None:
        """A finished batch's episodes and facts, or None."""
        path = self._path(batch)
        if not path.is_file():
            return None
        stored = json.loads(path.read_text())
        return [EpisodeMetrics(**episode) for episode in stored["episodes"]], stored["facts"]

    def save(self, batch: tuple[int, int], result: BatchResult) -> None:
        """Keep a finished batch (atomically: an interrupted save leaves the batch missing, never half of it)."""

        def plain(value: Any) -> Any:  # numpy scalars and arrays, as the report writes them; NaN stays NaN
            return value.tolist() if hasattr(value, "tolist") else str(value)

        episodes, facts = result
        text = json.dumps({"episodes": [asdict(e) for e in episodes], "facts": facts}, default=plain)
        write_text_atomically(self._path(batch), text)

    def stored(
        self, batches: Sequence[tuple[int, int]], on_batch: Callable[[int], None] | None = None
    ) -> dict[int, BatchResult]:
        """The batches kept so far, by their index in ``batches`` (``on_batch`` is called with each one's
        episode count, as for a batch that runs)."""
        results = {}
        for k, batch in enumerate(batches):
            kept = self.load(batch)
            if kept is not None:
                results[k] = kept
                if on_batch is not None:
                    on_batch(len(kept[0]))
        return results

    @staticmethod
    def count_in(folder: Path) -> int:
        """Batches kept in a journal folder (0 where there is none)."""
        return sum(1 for _ in Path(folder).glob("batch_*.json"))

    @staticmethod
    def remove_folder(folder: Path) -> None:
        """Delete a journal folder (its report is written): the batches first and ``plan.json`` last, so that a
        folder left half-deleted still names the evaluation of the batches it holds."""
        folder = Path(folder)
        for path in folder.glob("batch_*.json"):
            path.unlink()
        (folder / JOURNAL_PLAN).unlink(missing_ok=True)
        folder.rmdir()


def join_batches(results: Sequence[BatchResult]) -> BatchResult:
    """The episodes and facts of batches in the order of the evaluation's episodes (a later batch's fact of a
    scene overwrites an earlier one's, as in one run over all of them)."""
    episodes: list[EpisodeMetrics] = []
    facts: dict[str, Any] = {}
    for batch_episodes, batch_facts in results:
        episodes += batch_episodes
        for key, per_scene in batch_facts.items():
            facts.setdefault(key, {}).update(per_scene)
    return episodes, facts


class Terminated(KeyboardInterrupt):
    """A SIGTERM, raised where the program runs as a Ctrl-C is (:func:`terminate_as_interrupt`)."""


EXIT_INTERRUPTED = {signal.SIGINT: 130, signal.SIGTERM: 143}
"""The exit code of a command stopped by a signal: 128 + the signal's number, as a shell reports it."""


def interrupt_exit_code(error: KeyboardInterrupt) -> int:
    """130 for a Ctrl-C (SIGINT), 143 for a :class:`Terminated` (SIGTERM)."""
    return EXIT_INTERRUPTED[signal.SIGTERM if isinstance(error, Terminated) else signal.SIGINT]


@contextlib.contextmanager
def _signals_handled(signums: Sequence[int], handler: Callable[[int, Any], None]) -> Iterator[None]:
    """Within the block, ``handler`` handles ``signums``; the earlier handlers come back after it. Outside the
    main thread, where no handler can be set, the block runs unchanged."""
    try:
        earlier = {signum: signal.signal(signum, handler) for signum in signums}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for signum, handler_before in earlier.items():
            signal.signal(signum, handler_before)


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, a SIGTERM raises :class:`Terminated` (a KeyboardInterrupt) in the main thread.

    Python's default for SIGTERM ends the process at once: no ``finally`` runs, so an atomic write in progress
    leaves its temporary behind. Raised as an exception, it unwinds as Ctrl-C does.
    """

    def raise_terminated(signum: int, frame: Any) -> None:
        raise Terminated()

    with _signals_handled((signal.SIGTERM,), raise_terminated):
        yield


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Within the block, a SIGINT or SIGTERM waits: it is delivered again, to the handler of before, when the
    block ends. For writes that belong together (a checkpoint and its resume state at the same step), which an
    interruption between them would leave disagreeing."""
    pending: list[int] = []
    try:
        with _signals_handled((signal.SIGINT, signal.SIGTERM), lambda signum, frame: pending.append(signum)):
            yield
    finally:
        if pending:  # delivered once the handlers of before are back
            signal.raise_signal(pending[0])
