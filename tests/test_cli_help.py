"""The gearcm parsers: every option's help shows its default; --help imports nothing heavy."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from importlib.metadata import entry_points

import pytest

from synth.app.cli import HelpFormatter, build_parser, listed_help

COMMANDS = sorted(ep.name for ep in entry_points(group="gearcm.commands"))
PAPER_ITEMS = sorted(ep.name for ep in entry_points(group="gearcm.paper"))
# What the parsers must not load: the heavy stacks are imported when a command runs.
HEAVY = ("numpy", "scipy", "sklearn", "skops", "pandas", "pyarrow", "dask", "distributed",
         "matplotlib", "mcap", "gymnasium", "websockets", "jsonschema", "skfem", "gmsh")


def _command_parser(words: list[str]) -> argparse.ArgumentParser:
    parser = build_parser(words)
    for word in words:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[word]
    return parser


def _undocumented(parser: argparse.ArgumentParser) -> list[str]:
    bad = []
    for action in parser._actions:
        if (not action.option_strings or action.nargs == 0 or action.required
                or action.default is argparse.SUPPRESS):
            continue  # positionals, flags (off by default), required options, --help
        text = HelpFormatter("x")._get_help_string(action)
        if not action.help or "default" not in text or (
                action.default is None and "default" not in action.help):
            bad.append(f"{action.option_strings[0]}: {action.help!r}")
    return bad


@pytest.mark.parametrize("words", [[c] for c in COMMANDS] + [["paper", i] for i in PAPER_ITEMS],
                         ids=" ".join)
def test_every_option_says_its_default(words):
    """A None default must be explained in words ("default: cores"), not shown as None."""
    assert _undocumented(_command_parser(words)) == []


def test_help_formatter_shows_defaults_and_lists_them_plainly():
    parser = argparse.ArgumentParser(formatter_class=HelpFormatter)
    parser.add_argument("--levels", type=float, nargs="+", default=[0.0, 10.0], help="levels")
    parser.add_argument("--rpm", default="1000", help="speed (default %(default)s rpm)")
    parser.add_argument("--flag", action="store_true", help="a switch")
    text = " ".join(parser.format_help().split())
    assert "levels (default 0.0 10.0)" in text
    assert "speed (default 1000 rpm)" in text and "(default 1000 rpm) (default" not in text
    assert "a switch (default" not in text


def test_listing_reads_help_without_importing():
    for ep in entry_points(group="gearcm.commands"):
        module = __import__(ep.value, fromlist=["HELP"])
        assert listed_help(ep.value) == module.HELP
    # A plug-in that cannot be found is listed as such instead of breaking the listing.
    assert listed_help("synth.app.commands.no_such_command").startswith("(unavailable")
    assert listed_help("no_such_package.command").startswith("(unavailable")


@pytest.mark.parametrize("words", [[], *([c] for c in COMMANDS),
                                   *(["paper", i] for i in PAPER_ITEMS)],
                         ids=" ".join)
def test_help_imports_nothing_heavy(words):
    """`gearcm [COMMAND] --help` builds its parser without the heavy stacks (fast start)."""
    code = ("import json, sys\n"
            "from synth.app.cli import build_parser\n"
            f"build_parser({words + ['--help']!r})\n"
            f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert json.loads(out) == []


def test_version(capsys):
    """`gearcm --version`, the first thing a new user types, was refused ("the following
    arguments are required: COMMAND")."""
    from synth import __version__
    from synth.app.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"gearcm {__version__}"


def test_train_help_names_the_pipeline_gearcm_run_trains():
    """`gearcm train --help` called resid-snr "gearcm run's pipeline" after run had moved to
    resid-path: a user reproducing the main job's model by hand trained the one before."""
    from learn.commands import run

    parser = _command_parser(["train"])
    text = next(a.help for a in parser._actions if "--feature-set" in a.option_strings)
    assert (f"gearcm run's pipeline is --mode baseline --feature-set {run.FEATURE_SET} "
            f"--model {run.DEFAULT_KIND}") in text
    run_parser = _command_parser(["run"])
    assert run_parser.get_default("feature_set") == run.FEATURE_SET
