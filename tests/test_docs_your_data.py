"""The shell commands of docs/your-data.md run as written, in their own folder (tests/test_readme_commands.py says
how, and runs every other page's). The page's commands read nothing the other pages write, so under ``--dist
loadfile`` they run beside the README's on the other test worker.
"""

from __future__ import annotations

import pytest
from test_readme_commands import ROOT, SEPARATE_PAGES, check_command, command_params, runner_for, shell_commands

PAGE = "your-data.md"
COMMANDS = shell_commands(ROOT / "docs" / PAGE)


@pytest.fixture(scope="module")
def runner(tmp_path_factory, request):
    return runner_for(COMMANDS, tmp_path_factory, request)


def test_the_page_is_run_here_and_not_with_the_others():
    assert PAGE in SEPARATE_PAGES and any(not c.skip for c in COMMANDS)


@pytest.mark.parametrize("index", **command_params(COMMANDS))
def test_shell_command_runs_as_written(index, runner):
    check_command(index, runner)
