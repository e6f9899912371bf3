from typer.testing import CliRunner

import nbvtai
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
