"""orchestration.cli.parser(command): a command line naming a sub-command is parsed by a parser that declares that
sub-command alone, with the same result, and the same messages, as the parser of every sub-command (the oracle);
anything else gets the full parser."""

from __future__ import annotations

import pytest

from orchestration import cli

LINES = {
    "run": ["run", "s.toml", "--no-plots", "--set", "a.b=1", "--set", "c.d=2", "--algorithm", "jacobi", "--stop",
            "2", "--isolate", "plant", "--real-time", "--format", "csv,parquet"],
    "inspect": ["inspect", "a.fmu"],
    "validate": ["validate", "s.toml", "--variant", "v", "--strict", "--delay-input", "a.u"],
    "export-ssp": ["export-ssp", "s.toml", "--ssv", "--parameter-set", "p", "--osp", "out"],
    "compare": ["compare", "s.toml", "--variants", "a,b", "--step", "0.02"],
    "sweep": ["sweep", "w.toml", "--workers", "3", "--run-timeout", "60", "--retry-failed"],
}
FAILING = [["bogus", "s.toml"], [], ["run"], ["run", "s.toml", "--no-such-option"], ["run", "s.toml", "--stop", "x"],
           ["sweep", "w.toml", "--workers"], ["run", "--help"], ["--help"], ["-h", "run"], ["inspect"]]


def _choices(p) -> list[str]:
    return list(p._subparsers._group_actions[0].choices)


def _parsed(p, line):
    ns = vars(p.parse_args(line))
    handler = ns.pop("handler")
    return ns, getattr(handler, "__qualname__", None)


def test_names_are_the_subcommands():
    assert _choices(cli.parser()) == list(cli.COMMAND_NAMES)


@pytest.mark.parametrize("command", cli.COMMAND_NAMES)
def test_one_subcommand_parses_as_all(command):
    line = LINES[command]
    assert _choices(cli.parser(command)) == [command]
    assert _parsed(cli.parser(command), line) == _parsed(cli.parser(), line)


def test_other_first_words_get_every_subcommand():
    for first in (None, "bogus", "-h", "s.toml", "Run"):
        assert _choices(cli.parser(first)) == list(cli.COMMAND_NAMES)


@pytest.mark.parametrize("line", FAILING, ids=lambda line: " ".join(line) or "empty")
def test_messages_and_statuses_are_the_full_parsers(line, capsys, monkeypatch):
    def run() -> tuple:
        with pytest.raises(SystemExit) as exit_info:
            cli.main(line)
        out = capsys.readouterr()
        return exit_info.value.code, out.out, out.err

    got = run()
    full = cli.parser
    monkeypatch.setattr(cli, "parser", lambda command=None: full())
    assert got == run()
    assert got[0] in (0, 2) and (got[1] or got[2])
