"""Every command the README and docs/*.md show runs as written, the way a newcomer on a fresh clone would run it.

* Shell blocks (```bash/sh/shell/console; in a console block with ``$ `` prompts only those lines) of README.md, then docs/*.md in name order, run one after another
  in one temporary folder (later commands read what earlier ones wrote, as a reader following the page
  would), each through ``bash`` with ``PHRI_SMALL=1`` (small default sizes; options written on the command
  line still win, see ``phri.cli._apps.SMALL_DEFAULTS``). Each must exit 0. A page whose commands need nothing
  the others write (:data:`SEPARATE_PAGES`) runs in its own folder from its own test file, on the other worker.
* Not run, with the reason as the skip message: installs and the test suite (``.ci/run`` runs those on a clean
  clone), commands that need a sensor (``netft://``) or serve until stopped (``--loop``), and benchmarks (timings;
  their options are checked).
* Long commands (:data:`LONG_COMMANDS`: the demo, the paper's tables, the feature selection, scoring every decision
  of whole passes, the intention commands) are marked ``slow``: the default run
  leaves them out (this file stays within 3 minutes) and ``python -m pytest -m slow`` runs them, in page order with
  the commands before them (docs/testing.md). A command that reads what a left-out one writes is skipped, saying so.
* Every ``phri ...`` in backticks in README/docs prose and in ``--help`` texts names commands and options that
  exist; every ``python benchmarks/X.py --flag`` names a script and flags that exist.
* Every ``from phri... import name`` in a python block imports.
"""

from __future__ import annotations

import ast
import importlib
import os
import re
import subprocess
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELL_LANGS = {"bash", "sh", "shell", "console", "zsh"}
#: A guard against a hung command, not a time budget: on a loaded machine a command takes several times its idle time
#: (`phri grinding train grinding.h5` ran past 180 s at load 9 beside the other test worker, 78 s at load 7 alone).
COMMAND_TIMEOUT_S = 600
#: Command paths (the words after ``phri``, a group's or the top level's) marked slow: those that take a minute or
#: more, and the intention commands (closed-loop simulations; collect -> train -> compare feed each other; the
#: default run's budget of 3 minutes has no room for them, tests/test_intent_*.py run their library and CLI).
LONG_COMMANDS = (("demo",), ("reproduce",), ("select",), ("evaluate-online",), ("intent",))


# ---------------------------------------------------------------- reading the pages
@dataclass(frozen=True)
class Command:
    page: str
    line: int
    text: str
    skip: str | None = None
    block: int = 0          # the fenced block's first line: commands of one block depend on each other

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}: {self.text[:70]}"


def fenced_blocks(path: Path) -> list[tuple[str, int, list[str]]]:
    """(language, first line number, lines) of each fenced code block."""
    blocks, lang, start, body = [], None, 0, []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        fence = re.match(r"^\s*```\s*([\w+-]*)", line)
        if fence and lang is None:
            lang, start, body = fence.group(1).lower() or "text", number + 1, []
        elif fence:
            blocks.append((lang, start, body))
            lang = None
        elif lang is not None:
            body.append(line)
    return blocks


def strip_comment(line: str) -> str:
    """The line without a shell comment (a ``#`` after whitespace, outside quotes)."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
    return line.rstrip()


def split_and(command: str) -> list[str]:
    """``a && b`` -> [a, b] (outside quotes)."""
    parts, quote, current = [], None, ""
    i = 0
    while i < len(command):
        ch = command[i]
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif command.startswith("&&", i):
            parts.append(current.strip())
            current, i = "", i + 2
            continue
        current += ch
        i += 1
    return [p for p in (*parts, current.strip()) if p]


def skip_reason(command: str) -> str | None:
    words = command.split()
    if not words:
        return "empty"
    if words[0] in ("python3", "python") and words[1:3] == ["-m", "venv"] or words[0] in (".", "source"):
        return "creates/activates the virtual environment: .ci/run does this on a clean clone"
    if "pip" in words[:3]:
        return "installs phri: .ci/run does this on a clean clone"
    if "pytest" in command:
        return "runs the test suite, which is where this runs"
    if "netft://" in command:
        return "needs a sensor or a running netft-sim (netft://); the loopback is tested in tests/test_netft_*.py"
    if "--loop" in words:
        return "serves until stopped (--loop)"
    if words[0] in ("python", "python3") and len(words) > 1 and words[1].startswith("benchmarks/"):
        return "a benchmark (timings; test_benchmark_options checks its script and flags)"
    if "<<" in command and words[0] in ("python", "python3"):
        return "a Python script at full size (PHRI_SMALL is the command line's); its phri imports are checked"
    return None


def long_command(command: str) -> bool:
    """Whether ``command`` is one of :data:`LONG_COMMANDS` (``phri grinding select ...`` or ``phri select ...``)."""
    words = command.split()
    path = tuple(words[1:3])
    return words[:1] == ["phri"] and any(path[:len(n)] == n or path[-len(n):] == n for n in LONG_COMMANDS)


def shell_commands(path: Path) -> list[Command]:
    commands = []
    for lang, start, body in fenced_blocks(path):
        if lang not in SHELL_LANGS:
            continue
        pending, first, heredoc = "", start, None
        prompted = lang == "console" and any(line.lstrip().startswith("$ ") for line in body)
        for offset, raw in enumerate(body):
            if heredoc is not None:                            # a here-document's body is part of its command
                pending += raw + "\n"
                if raw.strip() == heredoc:
                    commands.append(Command(path.name, first, pending.rstrip(), skip_reason(pending), start))
                    pending, heredoc = "", None
                continue
            line = strip_comment(raw)
            marker = re.search(r"<<-?\s*['\"]?(\w+)['\"]?", line)
            if marker and not pending:
                first, pending, heredoc = start + offset, line + "\n", marker.group(1)
                continue
            if prompted:                                       # `$ command` lines, the others are output
                if not line.lstrip().startswith("$ ") and not pending:
                    continue                                   # console output, not a command
                line = line.lstrip()[2:] if not pending else line
            if not pending:
                first = start + offset
            if line.endswith("\\"):
                pending += line[:-1] + " "
                continue
            text, pending = (pending + line).strip(), ""
            for part in split_and(text):
                commands.append(Command(path.name, first, part, skip_reason(part), start))
    return commands


#: Pages whose commands read nothing the other pages' commands write: each runs in its own test file and folder
#: (tests/test_docs_your_data.py), so that under ``--dist loadfile`` the pages' commands share the two test workers.
SEPARATE_PAGES = ("your-data.md",)
ALL_COMMANDS = [c for page in PAGES for c in shell_commands(page)]
COMMANDS = [c for c in ALL_COMMANDS if c.page not in SEPARATE_PAGES]


def python_blocks() -> list[tuple[str, int, str]]:
    """Python code blocks, and the bodies of ``python - <<'X'`` here-documents in shell blocks."""
    scripts = [(c.page, c.line, c.text.split("\n", 1)[1].rsplit("\n", 1)[0]) for c in ALL_COMMANDS
               if "<<" in c.text and c.text.split()[0] in ("python", "python3") and "\n" in c.text]
    return [(p.name, start, textwrap.dedent("\n".join(body))) for p in PAGES for lang, start, body in fenced_blocks(p)
            if lang in ("python", "py", "pycon")] + scripts


def inline_phri_commands() -> list[tuple[str, str]]:
    """(where, command) of each ``phri ...`` in backticks in the pages (a span may wrap a line)."""
    found = []
    for page in PAGES:
        text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.DOTALL)
        for span in re.findall(r"`(phri(?: [^`]*)?)`", text):
            found += [(page.name, " ".join(part.split())) for part in split_and(span) if part.startswith("phri")]
    return found


# ---------------------------------------------------------------- the command tree
def cli_root():
    import typer

    from phri.cli import app

    return typer.main.get_command(app)


def walk(root, prefix: tuple[str, ...] = ()):
    yield prefix, root
    if hasattr(root, "commands"):         # a group (typer carries its own copy of click: no isinstance)
        for name, sub in root.commands.items():
            yield from walk(sub, (*prefix, name))


def placeholder(token: str) -> bool:
    return (token.isupper() or "..." in token or token[:1] in "<[|/" or token in ("|", "/")
            or not re.fullmatch(r"[\w./:=,-]+", token))


def name_problems(command: str, root) -> list[str]:
    """Commands and options in ``command`` (``phri ...``) that do not exist; values are not checked."""
    tokens = command.split()[1:]
    cmd, path, problems, i = root, ["phri"], [], 0
    while i < len(tokens):
        token = tokens[i]
        if token.startswith("-") and len(token) > 1 and not re.fullmatch(r"-\d[\d.]*", token):
            name = token.split("=", 1)[0]
            param = next((p for p in cmd.params if name in (*p.opts, *p.secondary_opts)), None)
            if param is None and name != "--help":
                problems.append(f"{' '.join(path)} has no option {name}")
            elif (getattr(param, "param_type_name", "") == "option" and not param.is_flag and not param.count
                  and "=" not in token
                  and name not in param.secondary_opts):
                i += 1                                        # the option's value
        elif hasattr(cmd, "commands"):
            if token in cmd.commands:
                cmd = cmd.commands[token]
                path.append(token)
            elif not placeholder(token):
                problems.append(f"{' '.join(path)} has no command {token!r}")
                break
            else:
                break
        i += 1
    return problems


# ---------------------------------------------------------------- running the shell blocks
@dataclass
class Runner:
    commands: list[Command]                      # one folder's commands, in page order
    folder: Path
    selected: frozenset[int] = frozenset()       # the command indices this session runs as tests
    results: dict[int, subprocess.CompletedProcess] = field(default_factory=dict)

    def left_out(self, k: int) -> bool:
        """A long command this session does not select (``-m "not slow"``, the default): not run at all."""
        return long_command(self.commands[k].text) and k not in self.selected

    def env(self) -> dict[str, str]:
        bin_dir = str(Path(sys.executable).parent)
        return {**os.environ, "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""), "PHRI_SMALL": "1",
                "PHRI_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1",
                "PHRI_PROGRESS_INTERVAL_S": "30", "MPLBACKEND": "Agg", "COLUMNS": "120"}

    def through(self, index: int) -> subprocess.CompletedProcess:
        """Run every runnable command up to ``index`` that has not run yet, in order; the result of ``index``."""
        for k in range(index + 1):
            if k in self.results or self.commands[k].skip or self.left_out(k):
                continue
            try:
                self.results[k] = subprocess.run(["bash", "-c", self.commands[k].text], cwd=self.folder,
                                                 env=self.env(), check=False, capture_output=True, text=True,
                                                 timeout=COMMAND_TIMEOUT_S)
            except subprocess.TimeoutExpired as exc:
                self.results[k] = subprocess.CompletedProcess(exc.cmd, 124, "", f"timed out after {exc.timeout} s")
        return self.results[index]


def runner_for(commands: list[Command], tmp_path_factory, request) -> Runner:
    """A module's runner: its commands in a fresh folder, knowing which of its commands this session selected."""
    selected = frozenset(item.callspec.params["index"] for item in request.session.items
                         if getattr(item, "originalname", "") == "test_shell_command_runs_as_written"
                         and item.module is request.module)
    return Runner(commands, tmp_path_factory.mktemp("fresh-clone"), selected)


def command_params(commands: list[Command]) -> dict:
    """``pytest.mark.parametrize`` arguments over ``commands``' indices (a long command marked slow)."""
    return {"argvalues": [pytest.param(i, marks=pytest.mark.slow) if long_command(c.text) and not c.skip else i
                          for i, c in enumerate(commands)], "ids": [c.id for c in commands]}


def check_command(index: int, runner: Runner) -> None:
    """The command at ``index`` (and every one before it not run yet) exits 0, or is skipped saying why."""
    command = runner.commands[index]
    if command.skip:
        pytest.skip(command.skip)
    result = runner.through(index)
    skipped_before = [c for k, c in enumerate(runner.commands[:index]) if c.block == command.block
                      and c.page == command.page and (c.skip or runner.left_out(k))]
    if result.returncode != 0 and skipped_before and "exist" in result.stderr:
        pytest.skip(f"reads what the skipped command at {command.page} line {skipped_before[-1].line} writes")
    assert result.returncode == 0, (f"{command.page} line {command.line}: `{command.text}` exited "
                                    f"{result.returncode}\n{(result.stdout + result.stderr)[-3000:]}")


@pytest.fixture(scope="module")
def runner(tmp_path_factory, request):
    return runner_for(COMMANDS, tmp_path_factory, request)


def test_the_pages_show_commands():
    runnable = [c for c in ALL_COMMANDS if not c.skip]
    assert any(c.text.startswith("phri grinding") for c in runnable) and any(
        c.text.startswith("phri intent") for c in runnable), [c.text for c in ALL_COMMANDS]
    assert {c.page for c in ALL_COMMANDS} >= {"README.md", *SEPARATE_PAGES}


@pytest.mark.parametrize("index", **command_params(COMMANDS))
def test_shell_command_runs_as_written(index, runner):
    check_command(index, runner)


def test_small_defaults_name_real_options():
    """A renamed option would make PHRI_SMALL silently run the full size: every entry must still exist."""
    from phri.cli._apps import SMALL_DEFAULTS

    commands = dict(walk(cli_root()))

    def check(node: dict, path: tuple[str, ...]):
        for key, value in node.items():
            if isinstance(value, dict):
                assert (*path, key) in commands, f"PHRI_SMALL names a missing command {' '.join((*path, key))}"
                check(value, (*path, key))
            else:
                names = {p.name for p in commands[path].params}
                assert key in names, f"PHRI_SMALL: {' '.join(path)} has no parameter {key!r}"

    check(SMALL_DEFAULTS, ())


@pytest.mark.parametrize("where, command", inline_phri_commands())
def test_inline_command_names_exist(where, command):
    assert name_problems(command, cli_root()) == [], f"{where}: `{command}`"


def help_texts() -> list[tuple[str, str]]:
    texts = []
    for path, cmd in walk(cli_root()):
        name = " ".join(("phri", *path))
        texts.append((name, cmd.help or ""))
        texts.extend((f"{name} {p.name}", getattr(p, "help", None) or "") for p in cmd.params)
    return texts


def test_help_examples_name_real_commands():
    root, problems = cli_root(), []
    for where, text in help_texts():
        for example in re.findall(r"[`'](phri(?: [^`']*)?)[`']", text):
            problems += [f"--help of {where}: {p}" for p in name_problems(" ".join(example.split()), root)]
    assert problems == []


def benchmark_mentions() -> list[tuple[str, str, list[str]]]:
    found = []
    for page in PAGES:
        for script, args in re.findall(r"python3? (benchmarks/[\w.]+\.py)([^`\n]*)", page.read_text(encoding="utf-8")):
            found.append((page.name, script, re.findall(r"(--[\w-]+)", strip_comment(args))))
    return found


@pytest.mark.parametrize("page, script, flags", benchmark_mentions(), ids=lambda v: str(v))
def test_benchmark_options(page, script, flags):
    assert (ROOT / script).is_file(), f"{page} names {script}, which does not exist"
    if not flags:
        return
    source = (ROOT / script).read_text(encoding="utf-8")
    missing = [f for f in flags if f not in source]
    assert missing == [], f"{page}: {script} has no option(s) {missing}"


@pytest.mark.parametrize("page, line, code", python_blocks(), ids=lambda v: str(v)[:40])
def test_python_block_compiles_and_its_phri_imports_exist(page, line, code):
    tree = ast.parse(code, filename=f"{page}:{line}")
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "phri":
            module = importlib.import_module(node.module)
            missing = [a.name for a in node.names if not hasattr(module, a.name)]
            assert missing == [], f"{page} line {line}: {node.module} has no {missing}"


def test_the_name_check_catches_a_wrong_command_or_option():
    root = cli_root()
    assert name_problems("phri grinding trian rec.h5", root) == ["phri grinding has no command 'trian'"]
    assert name_problems("phri grinding train rec.h5 --epochs 3", root) == ["phri grinding train has no option --epochs"]
    assert name_problems("phri --threads 2 grinding train rec.h5 --window-ms 5 -o m.pt --overwrite", root) == []
