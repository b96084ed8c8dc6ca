"""The CLI's conventions for every command: help readable at 80 columns, one-line usage errors
(in-process, typer's CliRunner, and through the installed entry point)."""

from __future__ import annotations

import re
from typing import Any

import pytest
import typer.main
from typer.testing import CliRunner

from gaitlab.cli import main
from gaitlab.cli._app import app


def _commands(group: Any, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Any]]:
    out = []
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):
            out.extend(_commands(cmd, (*path, name)))
        else:
            out.append(((*path, name), cmd))
    return out


ROOT = typer.main.get_command(app)
COMMANDS = _commands(ROOT)


def test_every_command_is_found() -> None:
    names = {" ".join(p) for p, _ in COMMANDS}
    assert {"analyze", "batch", "simulate", "demo", "norms build", "dataset build"} <= names


@pytest.mark.parametrize("path, command", COMMANDS, ids=[" ".join(p) for p, _ in COMMANDS])
def test_help_at_80_columns_shows_every_option_whole(monkeypatch, path, command) -> None:
    monkeypatch.setenv("COLUMNS", "80")
    result = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "80"})
    assert result.exit_code == 0, result.output
    text = result.stdout
    assert "…" not in text
    assert max(len(line) for line in text.splitlines()) <= 80
    shown = set(re.findall(r"(?<![\w-])--?[\w-]+", text))  # whole words only, no "--strict-metad"
    for param in command.params:
        for name in (*param.opts, *param.secondary_opts):
            if name.startswith("-"):
                assert name in shown, (path, name)


def test_simulate_odometry_is_one_flag_pair() -> None:
    text = CliRunner().invoke(app, ["simulate", "--help"]).stdout
    assert "--odometry / --no-odometry" in text
    assert "--no-no-odometry" not in text


@pytest.mark.parametrize(
    "args, names",
    [
        (["batch", "sessions/"], "'--out'"),
        (["batch", "sessions/", "--out", "o", "--jobs", "0"], "'--jobs'"),
        (["analyze"], "'session'"),
        (["analyze", "s.bag", "--cutoff-hz", "fast"], "'--cutoff-hz'"),
        (["metrics", "t.csv", "--frob"], "--frob"),
        (["simulate", "s.bag", "--duration", "long"], "'--duration'"),
        (["simulate", "s.bag", "--speed", "9"], "--speed"),
        (["report"], "'session"),
        (["norms", "build", "--bad"], "--bad"),
        (["demo", "--seed", "x"], "'--seed'"),
        (["inspect", "s.bag", "--json", "--bogus"], "--bogus"),
        (["nosuchcommand"], "'nosuchcommand'"),
    ],
)
def test_usage_errors_are_one_line_naming_the_option(tmp_path, monkeypatch, capsys, args, names):
    monkeypatch.chdir(tmp_path)  # nothing may be written, wherever it would go
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    assert result.stdout == ""
    err = result.stderr
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert names in err and "Usage:" not in err and "╭" not in err
    # the installed command (main) says the same
    assert main(args) == 2
    assert capsys.readouterr().err == err
    assert list(tmp_path.iterdir()) == []


def test_no_arguments_still_shows_the_help() -> None:
    result = CliRunner().invoke(app, [])
    assert "Usage: " in result.output and "analyze" in result.output
