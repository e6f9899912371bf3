import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import nbvtai
from cli.app import EXIT_BAD_INPUT, EXIT_FAILED, fail
from cli.main import app

runner = CliRunner()


def test_cli_help_exits_zero():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0, result.output
    assert "info" in result.output


def test_cli_version_prints_the_package_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert nbvtai.__version__ in result.output


def test_cli_info_shows_the_arch():
    result = runner.invoke(app, ["info", "--arch", "cpu"])
    assert result.exit_code == 0, result.output
    assert "taichi arch" in result.output and "cpu" in result.output


def _bad_report(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    return str(bad)


# One bad input per command; each must end in the same one-line error and exit code.
BAD_INPUTS = {
    "info": lambda tmp: ["info", "--arch", "abacus"],
    "preprocess": lambda tmp: ["preprocess", "--out", str(tmp / "d"), "--up-axis", "w", "--no-progress"],
    "render": lambda tmp: ["render", str(tmp / "no.obj"), "--pose", *"0 0 9 90 0".split(), "--out", str(tmp / "v.npz")],
    "eval": lambda tmp: ["eval", "--dataset", str(tmp), "--out", str(tmp / "r.json")],
    "experiment": lambda tmp: ["experiment", str(tmp / "missing.yaml"), "--out", str(tmp / "study")],
    "plot-experiment": lambda tmp: ["plot-experiment", _bad_report(tmp), "--out", str(tmp / "e.png")],
    "plot-coverage": lambda tmp: ["plot-coverage", _bad_report(tmp), "--out", str(tmp / "c.png")],
    "show": lambda tmp: ["show", _bad_report(tmp), "--scene", "house", "--out", str(tmp / "s.png")],
    "train": lambda tmp: ["train", "--config", str(tmp / "missing.yaml"), "--out", str(tmp / "run")],
    "plot-training": lambda tmp: ["plot-training", str(tmp / "no_run"), "--out", str(tmp / "t.png")],
    "plot-time-to-quality": lambda tmp: ["plot-time-to-quality", str(tmp / "no_run"), "--out", str(tmp / "q.png")],
    "export-policy": lambda tmp: ["export-policy", str(tmp / "missing.zip"), "--out", str(tmp / "p.zip")],
    "table": lambda tmp: ["table", _bad_report(tmp)],
    "docs": lambda tmp: ["docs", "--check", "--root", str(tmp)],
}  # fmt: skip


def test_every_command_is_covered_by_a_bad_input_case():
    assert {command.name or command.callback.__name__ for command in app.registered_commands} == set(BAD_INPUTS)


@pytest.mark.parametrize("command", sorted(BAD_INPUTS))
def test_bad_input_is_one_error_line_and_exit_code_2(command, tmp_path):
    result = runner.invoke(app, BAD_INPUTS[command](tmp_path))
    assert result.exit_code == EXIT_BAD_INPUT == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    assert result.stdout == ""  # errors go to stderr, so that a pipe of the output stays clean


def test_usage_errors_keep_clicks_exit_code():
    result = runner.invoke(app, ["eval", "--no-such-option"])
    assert result.exit_code == EXIT_BAD_INPUT


def test_fail_prints_the_message_verbatim(capsys):
    exit_error = fail("data/[odd]/x.yaml: key '[0]' is [bold]wrong[/bold]", EXIT_FAILED)
    assert exit_error.exit_code == 1
    assert capsys.readouterr().err.strip() == "error: data/[odd]/x.yaml: key '[0]' is [bold]wrong[/bold]"


def test_cli_runs_as_a_module_from_the_checkout():
    root = Path(__file__).resolve().parent.parent
    result = subprocess.run(
        [sys.executable, "-m", "cli.main", "--version"], cwd=root, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f"nbvtai {nbvtai.__version__}"
