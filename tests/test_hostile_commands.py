"""The hostile suite over every command (issue 25): each command and subcommand of ``railmr``
gets bad flags, bad numbers (nan, inf, negative, huge), an ``--out`` that is a file, missing
files and a bad parameter file, and answers each with one line on stderr and exit 2.

Every case calls ``railmr`` in this process (``railmr_mj.apps.cli.main``, as
``test_hostile_surfaces.py`` does) from one scratch folder, and asserts the exit code, one
stderr line naming the cause without a traceback, no NaN on stdout, and that the folder's files
are byte for byte what they were (nothing written, nothing damaged: an ``--out`` that is a file
keeps its content, a refused ``compare`` or ``damper map`` records no spec). The deeper attacks
on ``run``, ``sweep``, ``compare``, ``stability`` and ``damper fit/check/map`` are in
``test_hostile.py``, ``test_hostile_surfaces.py`` and ``test_reliability_properties.py``;
:func:`test_every_command_is_attacked` fails when a command is added without cases here.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import signal

import pytest
from hostile import fingerprint

from railmr_mj.apps.cli import build_parser, main

NOTICE = "railmr: compiling kernels"  # the first-use notice of a cold numba cache, not an error
HUGE_SEED = str(2**64)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """The working folder of every case: a bad parameter file, a file where a folder is
    expected, a damper record, a file with Rerun's header and one without."""
    d = tmp_path_factory.mktemp("hostile_commands")
    (d / "bad.toml").write_text("[vehicle]\nmc = -1\n")
    (d / "file.txt").write_text("a file, not a folder\n")
    (d / "notrrd.rrd").write_text("not a recording\n")
    (d / "fake.rrd").write_bytes(b"RRF2" + bytes(60))
    (d / "rec.csv").write_text("t,x,F,v\n" + "".join(
        f"{i * 1e-3!r},{0.005 * math.sin(i * 0.0314)!r},{100 * math.sin(i * 0.05)!r},0\n" for i in range(200)))
    return d


CASES: list[tuple[str, str]] = [
    # the command itself
    ("", "required: command"),
    ("bogus-command", "invalid choice"),
    # matrices
    ("matrices --params bad.toml", "mc must be > 0"),
    ("matrices --config bogus", "invalid choice"),
    ("matrices --damper nosuch", "unknown damper"),
    # modes
    ("modes --engine bogus", "invalid choice"),
    ("modes --params /dev/zero", "not a regular file"),
    # run (the rest: test_hostile.py::test_run_flags and the property tests)
    ("run --export csv", "give --out DIR too"),
    # view: every refusal before a viewer is started
    ("view", "required: FILE.rrd"),
    ("view nofile.rrd", "no recording at nofile.rrd"),
    ("view notrrd.rrd", "not a Rerun recording"),
    ("view fake.rrd --time 1", "go with --screenshot"),
    ("view fake.rrd --screenshot o.png --time nan", "--time must be a finite time"),
    ("view fake.rrd --screenshot o.png --time -1", "--time must be a finite time"),
    ("view fake.rrd --screenshot o.png --time inf", "--time must be a finite time"),
    ("view fake.rrd --screenshot o.png --size 1x1", "between 320x240"),
    # sweep and compare (the rest: test_hostile.py, test_reliability_properties.py)
    ("sweep --out file.txt --duration 0.2 --workers 1 --no-progress", "File exists"),
    ("compare --controllers passive --duration 0.2 --workers 0 --out c --no-progress", "workers must be"),
    # validate
    ("validate --seed -1", "--seed must be from 0 to 2**53"),  # was numpy's unnamed error
    (f"validate --seed {HUGE_SEED}", "--seed must be from 0 to 2**53"),  # was accepted
    ("validate --level nan", "level must be finite"),
    ("validate --duration -1", "--duration must be > 0"),
    ("validate --speed-kmh 100", "--speed-kmh sets the speeds of validate --model full"),
    ("validate --model full --speed-kmh nan", "finite speeds > 0"),
    ("validate --model full --seed -1", "--seed must be"),
    # reproduce: every refusal before its first run
    ("reproduce --workers 0", "--workers must be >= 1"),
    ("reproduce --params bad.toml --out r", "mc must be > 0"),
    ("reproduce --damper nosuch --out r", "unknown damper"),
    ("reproduce --out file.txt", "File exists"),
    ("reproduce --out file.txt/sub", "Not a directory"),
    # damper-demo and damper demo (the same command)
    ("damper-demo --params bad.toml", "mc must be > 0"),
    ("damper-demo --damper nosuch", "unknown damper"),
    ("damper-demo --bogus", "unrecognized arguments"),
    ("damper demo --params /nonexistent/p.toml", "not found"),
    ("damper demo --vehicle nosuch", "unknown vehicle"),
    # damper (the group)
    ("damper", "required: SUBCOMMAND"),
    ("damper bogus", "invalid choice"),
    # damper fit (the rest: test_hostile_surfaces.py, test_reliability_properties.py)
    ("damper fit rec.csv", "required: --out"),
    ("damper fit nofile.csv --out f", "damper record not found"),
    ("damper fit /dev/zero --out f", "not a regular file"),  # was read until memory ran out
    ("damper fit rec.csv --out f --seed -1", "--seed must be from 0 to 2**53"),  # was numpy's
    ("damper fit rec.csv --out f --max-residual-ratio nan", "--max-residual-ratio must be in (0, 1]"),
    ("damper fit rec.csv --out file.txt --no-progress", "is a file, not a folder"),  # was after the fit
    ("damper fit rec.csv --out file.txt/sub --no-progress", "is a file, not a folder"),
    # damper check
    ("damper check", "required: DATA.csv"),
    ("damper check nofile.csv", "damper record not found"),
    ("damper check /dev/zero", "not a regular file"),  # hung
    ("damper check rec.csv --damper bad.toml", "a damper file holds only"),
    # damper map (its grid: test_hostile_surfaces.py::test_a_bad_map_grid_is_one_line)
    ("damper map --workers 0 --out m", "workers must be"),  # was after the passive-best search
    ("damper map --params bad.toml --out m --duration 0.2", "mc must be > 0"),  # recorded its spec
    ("damper map --duration nan --out m", "must be finite"),
    ("damper map --damper nosuch --out m --duration 0.2", "unknown damper"),
    ("damper map --out file.txt --no-progress --duration 0.2", "File exists"),
    # stability (the rest: test_hostile_surfaces.py)
    ("stability --model bogus", "invalid choice"),
    ("stability --model wheelset --speeds nan:1:2", "--speeds must be START:STOP:STEP"),
    ("stability --model wheelset --speeds 100:300:100 --out file.txt/sub", "Not a directory"),
    ("stability --model full --params bad.toml --speeds 100:300:100", "mc must be > 0"),
    # compile: its only inputs are --jobs and --force
    ("compile --jobs 0", "--jobs must be >= 1"),
    ("compile --jobs x", "invalid int value"),
    ("compile --bogus", "unrecognized arguments"),
]


def _refused(capsys, argv: list[str], words: str) -> None:
    capsys.readouterr()
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own exit (its error prints one line first)
        rc = exc.code
    cap = capsys.readouterr()
    lines = [line for line in cap.err.splitlines() if line.strip() and not line.startswith(NOTICE)]
    assert "Traceback" not in cap.err and "Warning" not in cap.err, cap.err[-2000:]
    assert not re.search(r"\bnan\b", cap.out, re.IGNORECASE), cap.out[-2000:]
    assert rc == 2, (rc, cap.err[-2000:])
    assert len(lines) == 1 and lines[0].startswith("railmr") and "internal error" not in lines[0], lines
    assert words in lines[0], lines[0]


def _commands(parser: argparse.ArgumentParser, prefix: str = "") -> set[str]:
    """Every command path of ``parser`` ("run", "damper", "damper fit", …)."""
    found = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                path = f"{prefix} {name}".strip()
                found |= {path} | _commands(sub, path)
    return found


COMMANDS = _commands(build_parser())


def _command(args: str) -> str:
    """The command a case attacks: its longest leading words that are a command ("" for none)."""
    words = args.split()
    return next((" ".join(words[:n]) for n in (2, 1) if " ".join(words[:n]) in COMMANDS), "")


BY_COMMAND: dict[str, list[tuple[str, str]]] = {}
for _case in CASES:
    BY_COMMAND.setdefault(_command(_case[0]), []).append(_case)


@pytest.mark.parametrize("command", sorted(BY_COMMAND), ids=[c or "(none)" for c in sorted(BY_COMMAND)])
def test_each_command_refuses_bad_input_in_one_line(capsys, monkeypatch, scratch, command):
    """The cases of one command in turn (a case costs a few tens of ms: one test per command)."""
    monkeypatch.chdir(scratch)
    before = fingerprint(scratch)
    for args, words in BY_COMMAND[command]:
        _refused(capsys, args.split(), words)
        assert fingerprint(scratch) == before, args  # nothing written (lock files aside) or damaged


def test_every_command_is_attacked():
    """A command or subcommand added to the CLI without hostile cases here fails this test."""
    assert {"reproduce", "view", "compile", "matrices", "damper-demo", "damper demo"} <= COMMANDS
    assert COMMANDS - set(BY_COMMAND) == set()


def test_a_fifo_is_refused_not_waited_on(capsys, tmp_path):
    """A FIFO without a writer as an input file is refused in one line: opening it blocked
    `--params`, damper records and track files until killed (the review's finding)."""
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)

    def hung(signum, frame):
        raise TimeoutError("the command waited on the FIFO")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(30)
    try:
        for argv in (["modes", "--params", str(fifo)], ["damper", "check", str(fifo)],
                     ["run", "--track", str(fifo), "--duration", "0.1"]):
            _refused(capsys, argv, "not a regular file")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
