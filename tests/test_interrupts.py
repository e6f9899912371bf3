"""Interrupted runs: a stopped nbv eval keeps its finished batches and a rerun does only the rest, a stopped
nbv train resumes exactly, a full disk stops nbv preprocess with nothing partial left, and the temporary
folders of killed scene workers go."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import PROCEDURAL_CLI_ARGS
from typer.testing import CliRunner

from cli.main import app
from nbvtai.reporting.reports import read_report

ROOT = Path(__file__).resolve().parent.parent


def _nbv(*args: str, **kwargs) -> subprocess.Popen:
    """``nbv ARGS`` in a process of its own (run from the checkout), its output captured."""
    command = [sys.executable, "-m", "cli.main", *args]
    return subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def _terminate_when(process: subprocess.Popen, ready, timeout_s: float = 600.0) -> tuple[int, str]:
    """Send SIGTERM to ``process`` as soon as ``ready()`` holds; its exit code and stderr."""
    deadline = time.monotonic() + timeout_s
    while not ready():
        assert process.poll() is None, f"ended before it could be stopped: {process.communicate()}"
        assert time.monotonic() < deadline, "never got ready"
        time.sleep(0.02)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=timeout_s)
    return process.returncode, err


def _leftovers(folder: Path) -> list[Path]:
    """Temporary files of the atomic writer (``.NAME.tmpPID.SUFFIX``) under ``folder``."""
    return [path for path in folder.rglob(".*.tmp*")]


def test_a_terminated_eval_keeps_its_batches_and_a_rerun_runs_only_the_rest(
    nbv_dataset, small_config, tmp_path, monkeypatch
):
    from nbvtai.workflows import evaluate

    # 3 scenes x 4 seeds, one scene at a time: twelve batches.
    common = ["eval", "--policy", "random-hemisphere", "--dataset", str(nbv_dataset), "--split", "train",
              "--views", "10", "--seeds", "0,1,2,3", "--num-envs", "1", "--config", str(small_config)]  # fmt: skip
    out = tmp_path / "stopped.json"
    journal = tmp_path / "stopped.batches"
    process = _nbv(*common, "--out", str(out))
    code, err = _terminate_when(process, lambda: any(journal.glob("batch_*.json")))
    kept = sorted(journal.glob("batch_*.json"))
    assert code == 143, err
    assert 1 <= len(kept) < 12 and (journal / "plan.json").is_file() and not out.exists()
    assert not _leftovers(tmp_path)  # the batch being written when the signal came is whole or absent
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines[-1] == f"interrupted: {len(kept)} finished batches kept in {journal}; the same nbv eval again " \
                        "runs only the rest"  # fmt: skip

    ran = []

    def counted(plan, batches, env, on_batch=None):
        ran.extend(batches)
        return run_plan_batches(plan, batches, env, on_batch)

    run_plan_batches = evaluate.run_plan_batches
    monkeypatch.setattr(evaluate, "run_plan_batches", counted)
    result = CliRunner().invoke(app, [*common, "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert len(ran) == 12 - len(kept)  # the kept ones are not run again
    assert not journal.exists()  # gone once the report is written
    monkeypatch.undo()

    whole = tmp_path / "whole.json"
    result = CliRunner().invoke(app, [*common, "--out", str(whole)])
    assert result.exit_code == 0, result.output
    resumed, reference = read_report(out), read_report(whole)
    assert len(reference["episodes"]) == 12 and len({e["auc"] for e in reference["episodes"]}) > 1
    for report in (resumed, reference):
        report.pop("wall_time_s")
    # json.dumps: NaN (an empty reconstruction) equals itself there
    assert json.dumps(resumed, sort_keys=True) == json.dumps(reference, sort_keys=True)


@pytest.mark.slow  # three training runs, as the exact-resume test of test_train.py; `pytest -m slow` runs it
def test_a_terminated_training_resumes_to_the_weights_of_an_uninterrupted_run(
    nbv_dataset, tmp_path, tiny_train_config
):
    import torch

    from nbvtai.policies.learned import load_policy, read_policy_file
    from nbvtai.workflows.run_state import read_training_state
    from nbvtai.workflows.train import train

    config = tmp_path / "train.yaml"
    config.write_text(yaml.safe_dump(tiny_train_config(nbv_dataset, total_timesteps=256)))
    run = tmp_path / "stopped"
    last = run / "checkpoints" / "last.safetensors"
    code, err = _terminate_when(_nbv("train", "--config", str(config), "--out", str(run)), last.is_file)
    assert code == 143, err
    assert err.strip().splitlines()[-1] == (
        f"interrupted: {last} and its resume state are kept; --resume continues from them"
    )
    assert not _leftovers(run)
    # The checkpoint and its resume state are of one step, short of the budget.
    step = read_policy_file(last).num_timesteps
    assert 0 < step < 256 and read_training_state(last.with_name("last_state.json"))["num_timesteps"] == step

    result = CliRunner().invoke(app, ["train", "--config", str(config), "--out", str(run), "--resume"])
    assert result.exit_code == 0, result.output
    train(config, tmp_path / "whole", progress=False)
    whole = load_policy(tmp_path / "whole" / "checkpoints" / "last.safetensors")[0].network.state_dict()
    resumed = load_policy(last)[0].network.state_dict()
    assert whole.keys() == resumed.keys()
    for name in whole:
        assert torch.equal(whole[name], resumed[name]), name


def _file_size_limit(limit_bytes: int):
    """A ``preexec_fn``: files larger than ``limit_bytes`` cannot be written (EFBIG, as on a full disk)."""

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return limit


def test_a_full_disk_stops_preprocess_with_one_line_and_no_partial_scene(procedural_cli, tmp_path):
    import shutil

    out = tmp_path / "d"
    procedural_cli("houses", out)
    scenes = sorted(path for path in out.iterdir() if path.is_dir())
    assert len(scenes) == 3
    before = {path: path.read_bytes() for scene in scenes for path in scene.iterdir()}
    lost = scenes[1]
    shutil.rmtree(lost)  # to be built again, on a disk that takes no file over 4 kB
    process = _nbv("preprocess", "--procedural", "houses", "--out", str(out), *PROCEDURAL_CLI_ARGS,
                   preexec_fn=_file_size_limit(4096))  # fmt: skip
    _, err = process.communicate(timeout=600)
    assert process.returncode == 1, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: {lost}/")
    assert "no space to write it (File too large" in lines[0] and "run again" in lines[0]
    assert not lost.exists() and not _leftovers(out)
    # The other scenes are as they were.
    assert {path: path.read_bytes() for scene in scenes[::2] for path in scene.iterdir()} == {
        path: data for path, data in before.items() if lost not in path.parents
    }
    # With space again, a rerun builds the scene that was lost.
    procedural_cli("houses", out)
    assert (lost / "meta.json").is_file()


def test_the_folders_of_killed_scene_workers_are_removed_and_a_running_ones_kept(tmp_path):
    from nbvtai.workflows.scale_out import SCENE_FOLDER_PREFIX, remove_orphaned_scene_folders

    ended = subprocess.Popen([sys.executable, "-c", "pass"])
    ended.wait()  # its pid now belongs to no process
    orphan = tmp_path / f"{SCENE_FOLDER_PREFIX}{ended.pid}-x1y2"
    running = tmp_path / f"{SCENE_FOLDER_PREFIX}{os.getpid()}-a3b4"
    other = tmp_path / "someone-else-123-abc"
    for folder in (orphan, running, other):
        (folder / "house").mkdir(parents=True)
        (folder / "house" / "mesh.npz").write_bytes(b"x")
    assert remove_orphaned_scene_folders(tmp_path) == [orphan]
    assert not orphan.exists() and running.is_dir() and other.is_dir()


def test_a_signal_waits_for_writes_that_belong_together_and_then_unwinds():
    from nbvtai.workflows.journal import Terminated, interrupt_exit_code, interrupts_deferred, terminate_as_interrupt

    earlier = signal.getsignal(signal.SIGTERM)
    done = []
    with pytest.raises(Terminated) as stopped:
        with terminate_as_interrupt():
            with interrupts_deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.01)
                done.append("the second write")  # not cut by the signal
            done.append("after the writes")  # the signal is delivered when they are done
    assert done == ["the second write"]
    assert interrupt_exit_code(stopped.value) == 143 and interrupt_exit_code(KeyboardInterrupt()) == 130
    assert signal.getsignal(signal.SIGTERM) == earlier
