"""Every command the Makefile runs and the README and docs/ show exists as written: a moved
or renamed command, sub-command or option fails here. The Makefile's commands are parsed
whole (`make -n`); the documents' commands, which leave out what the reader fills in, by
their command path and the options they name. `make replay` runs for real."""
from __future__ import annotations

import argparse
import importlib.util
import re
import shlex
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _parser(module: str, argv: list[str]) -> argparse.ArgumentParser | None:
    """The argument parser of one of the project's command lines, None for another module."""
    if module == "cosim":
        from cosim.__main__ import build_parser

        return build_parser(argv)
    if module == "can_bus":
        from can_bus.__main__ import build_parser as can_parser

        return can_parser()
    if module == "fmus":
        from fmus.__main__ import build_parser as fmus_parser

        return fmus_parser()
    return None


def _subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(subs[0].choices) if subs else {}


def shown_command_problem(module: str, words: list[str], elided: bool = False) -> str | None:
    """What is wrong with a command as a document shows it (its sub-commands must exist,
    down to one that takes no other unless the rest is `elided`, and every option it names
    must be one of the command's), or None."""
    parser = _parser(module, words)
    if parser is None:
        return None if importlib.util.find_spec(module) else f"no module {module}"
    path = [module]
    for w in words:
        subs = _subparsers(parser)
        if w.startswith("-"):
            opt = w.split("=")[0]
            if opt not in parser._option_string_actions:
                return f"{' '.join(path)} has no option {opt}"
        elif subs:
            if w not in subs:
                return f"{' '.join(path)} has no command {w!r} (it has {', '.join(subs)})"
            parser = subs[w]
            path.append(w)
    if _subparsers(parser) and not elided:
        return f"{' '.join(path)} names no command"
    return None


def _python_m(words: list[str]) -> tuple[str, list[str]] | None:
    """(module, arguments) of a `python -m MODULE ...` command line, else None."""
    for i, w in enumerate(words[:-2]):
        if re.fullmatch(r"(\S*/)?python3?", w) and words[i + 1] == "-m":
            return words[i + 2], words[i + 3:]
    return None


def shell_commands(line: str) -> list[list[str]]:
    """The simple commands of a shell line (split at |, &&, ;, &, parentheses), each without its
    redirections."""
    lex = shlex.shlex(line, posix=True, punctuation_chars=True)
    lex.whitespace_split = True
    out: list[list[str]] = [[]]
    redirect = False
    for tok in lex:
        if tok in ("|", "||", "&&", ";", "&", "(", ")"):
            out.append([])
        elif tok in (">", ">>", "<", ">&"):
            if out[-1] and out[-1][-1].isdigit():     # 2>&1: the descriptor is no argument
                out[-1].pop()
            redirect = True
        elif redirect:
            redirect = False
        else:
            out[-1].append(tok)
    return [c for c in out if c]


def make_targets() -> list[str]:
    phony = re.search(r"^\.PHONY:(.*)$", (ROOT / "Makefile").read_text(), re.M)
    assert phony, "the Makefile lists its targets in .PHONY"
    return phony.group(1).split()


def make_commands(target: str, tmp: Path) -> list[str]:
    """The command lines `make TARGET` runs, without running them."""
    out = subprocess.run(["make", "-n", "--no-print-directory", target, f"RESULTS={tmp}"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    return [line for line in out.replace("\\\n", " ").splitlines() if line.strip()]


@pytest.mark.parametrize("target", make_targets())
def test_every_make_target_runs_commands_that_exist(target, tmp_path):
    for line in make_commands(target, tmp_path):
        for words in shell_commands(line):
            part = " ".join(words)
            cmd = _python_m(words)
            if cmd is None:
                continue
            module, args = cmd
            parser = _parser(module, args)
            if parser is None:
                assert importlib.util.find_spec(module), f"make {target}: {part.strip()}: no module {module}"
                continue
            try:
                parser.parse_args(args)
            except SystemExit as exc:
                pytest.fail(f"make {target}: `{part.strip()}` does not parse (exit {exc.code})")


def documented_commands() -> list[tuple[str, str]]:
    """(where, command) for every `python -m ...` and `cosim ...` command in backticks or
    in a code block of the README and docs/ (placeholders in [brackets] left out)."""
    found = []
    for doc in DOCS:
        text = doc.read_text()
        blocks = re.findall(r"```(?:sh|bash|console)?\n(.*?)```", text, re.S)
        spans = re.findall(r"(?<!`)`([^`\n]+)`(?!`)", re.sub(r"```.*?```", "", text, flags=re.S))
        lines = [ln.split("#")[0] for b in blocks for ln in b.splitlines()] + spans
        for ln in lines:
            ln = re.sub(r"\[[^\]]*\]", "", ln).strip()
            if re.match(r"(\S*/)?python3? -m \S+", ln) or re.match(r"cosim [a-z]", ln):
                found.append((doc.name, ln))
    return list(dict.fromkeys(found))


def test_the_documents_show_commands_and_the_known_bad_is_caught():
    cmds = [c for _, c in documented_commands()]
    assert any(c.endswith("cosim run vertical_acrylic") for c in cmds) and len(cmds) > 30
    # what this test exists to catch: a command that moved (can_bus replay became cosim replay)
    assert "no command 'replay'" in shown_command_problem("can_bus", ["replay", "x.log"])
    assert "no option --quick" in shown_command_problem("cosim", ["run", "--quick"])
    assert shown_command_problem("cosim", ["elbow-map", "--quick"]) is None


@pytest.mark.parametrize("where,command", documented_commands())
def test_every_documented_command_exists(where, command):
    words = [w for w in shlex.split(command) if w != "..."]
    module, args = _python_m(words) or ("cosim", words[1:])
    problem = shown_command_problem(module, args, elided="..." in command)
    assert problem is None, f"{where}: `{command}`: {problem}"


@pytest.mark.slow
def test_make_replay_replays_the_shipped_log(tmp_path):
    res = subprocess.run(["make", "--no-print-directory", "replay", f"RESULTS={tmp_path}"], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "feedback within tolerance" in res.stdout and (tmp_path / "replay" / "replay.json").is_file()


@pytest.mark.parametrize("module, argv", [("cosim", ["run", "vertical_glossy", "--no-plot"]),
                                          ("cosim", ["design", "vertical", "--pipe-diam", "0.075"]),
                                          ("can_bus", ["load", "--rat", "100"]),
                                          ("fmus", ["build-all", "--compil", "pymoca"])])
def test_an_abbreviated_option_is_refused(module, argv):
    """A misspelt option fails instead of matching the option it abbreviates."""
    with pytest.raises(SystemExit) as exc:
        _parser(module, argv).parse_args(argv)
    assert exc.value.code == 2
