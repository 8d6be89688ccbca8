"""The documents' code runs: Python blocks of README.md and docs/*.md, and every gearcm command
line they show parses with the current options.

The ```python blocks of one document run in order in one fresh interpreter
(like a notebook), with a time limit, in a folder that holds the files they
name (``part-00000.mcap``: a shard written by the dataset stage).  Blocks
meant as illustration only must use another fence (```text, ```pycon).
docs/physics.md's block is run by test_docs.py, which also compares what it
prints with the document.
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_replay_helpers import write_test_shard

from synth.app.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
RUN_ELSEWHERE = {"physics.md"}  # test_docs.py
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)
TIMEOUT_S = 300


def _blocks(path: Path, language: str) -> list[str]:
    return [m.group(2) for m in FENCE.finditer(path.read_text()) if m.group(1) == language]


def _command_lines(path: Path) -> list[str]:
    """``gearcm ...`` commands of console blocks (``$ `` lines), bash blocks and inline code.

    A bare ``gearcm NAME`` in prose names the command and is left out.
    """
    text = path.read_text()
    lines = []
    for m in FENCE.finditer(text):
        if m.group(1) in ("console", "bash", "sh", "shell"):
            for line in m.group(2).splitlines():
                if m.group(1) == "console" and not line.startswith("$ "):
                    continue  # the program's output
                lines += [p.strip() for p in re.split(r"&&|\|", line.removeprefix("$ "))]
    lines += [c for c in re.findall(r"`(gearcm [^`]+)`", FENCE.sub("", text))
              if len(c.split()) > 2]
    return [c for c in lines if c.startswith("gearcm ")]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("docs")
    shard = write_test_shard(folder, seed=5, records_per_shard=4, mcap_block=50)
    shutil.copy(shard, folder / "part-00000.mcap")
    return folder


@pytest.mark.parametrize("doc", [d for d in DOCS if _blocks(d, "python")
                                 and d.name not in RUN_ELSEWHERE],
                         ids=lambda d: d.name)
def test_python_blocks_run(doc, workdir):
    code = "\n\n".join(_blocks(doc, "python"))
    res = subprocess.run([sys.executable, "-c", code], cwd=workdir, capture_output=True,
                         text=True, timeout=TIMEOUT_S)
    assert res.returncode == 0, f"{doc.name}:\n{res.stderr[-3000:]}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: d.name)
def test_command_lines_parse(doc):
    bad = []
    for line in _command_lines(doc):
        words = [w for w in shlex.split(line, comments=True)[1:] if w != "..."]
        if any(set(w) & set("|[]") for w in words) or not words or words[0].isupper():
            continue  # a synopsis (A|B, [OPTIONAL], gearcm COMMAND), not a command
        try:
            build_parser(words).parse_args(words)
        except SystemExit as exc:
            if exc.code != 0:  # 0: --help
                bad.append(line)
    assert bad == [], f"{doc.name}: commands the parser refuses: {bad}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: d.name)
def test_out_is_a_folder_in_the_commands_shown(doc):
    """``--out`` is a folder for every command: ``gearcm train --out m.skops`` and
    ``gearcm env train --out p.npz`` are the old file form, which gearcm now refuses."""
    old = [line for line in _command_lines(doc)
           if re.search(r"--out[ =]\S+\.(skops|npz)\b", line)]
    assert old == [], f"{doc.name}: --out given as a file: {old}"
