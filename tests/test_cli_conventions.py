"""Conventions every ``visuomotor`` command follows: ``--out`` defaults, stated exit codes, bad input → exit 2.

The parser is walked, so a command added later is held to the same rules without editing this file.
"""

from __future__ import annotations

import argparse
import re

import pytest

from visuomotor.cli import build_parser, main


def _leaves(p: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, p
        return
    for a in subs:
        for name, sp in a.choices.items():
            yield from _leaves(sp, (*path, name))


LEAVES = dict((" ".join(path), p) for path, p in _leaves(build_parser()))


def test_the_parser_has_every_command_group():
    for cmd in ("servo", "bench servo", "bench cell", "disassemble", "train vs", "evaluate vs", "perception train",
                "calibrate handeye", "lolimot fit", "track", "teleop", "console", "doctor"):
        assert cmd in LEAVES


@pytest.mark.parametrize("cmd", sorted(LEAVES))
def test_out_has_a_default_named_in_its_help(cmd):
    outs = [a for a in LEAVES[cmd]._actions if "--out" in a.option_strings]
    if not outs:
        return
    (out,) = outs
    assert not out.required, f"{cmd}: --out must not be required"
    m = re.search(r"\(default:? ([^)]+)\)", out.help or "")
    assert m, f"{cmd}: --out help must say its default, got {out.help!r}"
    if out.default is not None:  # train vs|contact derive the folder from the configuration
        assert str(out.default) == m.group(1), f"{cmd}: help says {m.group(1)!r}, default is {out.default!r}"
        assert str(out.default).startswith("out/"), f"{cmd}: outputs go under out/, got {out.default!r}"


@pytest.mark.parametrize("cmd", sorted(LEAVES))
def test_every_command_states_its_exit_codes(cmd):
    desc = LEAVES[cmd].description or ""
    assert re.search(r"\bexit\b", desc, re.IGNORECASE), f"{cmd}: --help must state the exit codes"
    if cmd != "doctor":
        assert "2 on bad input" in desc or "2 on" in desc, f"{cmd}: bad input must be stated as exit 2"


@pytest.mark.parametrize("argv, field", [
    (["bench", "servo", "--suites", "bogus"], "suite"),
    (["bench", "contact", "--stages", "bogus"], "stage"),
    (["lolimot", "fit", "--data", "/nonexistent/data.npz"], "--data"),
    (["lolimot", "evaluate", "--data", "/nonexistent/data.npz", "--model", "/nonexistent/m.npz"], "--model"),
    (["evaluate", "vs", "/nonexistent/run"], "/nonexistent/run"),
    (["evaluate", "vs", "/nonexistent/run", "--protocol", "table32"], "/nonexistent/run"),
    (["perception", "train", "--data", "/nonexistent/data"], "/nonexistent/data"),
    (["servo", "--scenario", "/nonexistent/s.yaml"], "/nonexistent/s.yaml"),
])
def test_bad_input_exits_2_with_a_one_line_message(argv, field, tmp_path, capsys):
    rc = main([*argv, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert field in err and "Traceback" not in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_crashed_benchmark_run_exits_1(capsys):
    from visuomotor.cli.common import _crashed

    assert _crashed([{"status": "ok"}, {"status": "ok"}]) == 0
    assert _crashed([{"status": "ok"}, {"id": "x/1", "status": "error", "error_message": "boom"}]) == 1
    assert "x/1" in capsys.readouterr().err
