"""The shell commands of docs/your-data.md run as written, in their own folder (tests/test_readme_commands.py says
how, and runs every other page's). The page's commands read nothing the other pages write, so under ``--dist
loadfile`` they run beside the README's on the other test worker.
"""

from __future__ import annotations

import pytest
import test_readme_commands as pages
from test_readme_commands import ROOT, check_command, command_params, runner_for, shell_commands

PAGE = "your-data.md"
COMMANDS = shell_commands(ROOT / "docs" / PAGE)


@pytest.fixture(scope="module")
def runner(tmp_path_factory, request):
    return runner_for(COMMANDS, tmp_path_factory, request)


def test_the_page_is_run_here_and_not_with_the_others():
    assert any(not c.skip for c in COMMANDS)
    assert [c for c in pages.COMMANDS if c.page == PAGE] == []                       # not run twice
    assert [c.text for c in pages.ALL_COMMANDS if c.page == PAGE] == [c.text for c in COMMANDS]   # nor left out


@pytest.mark.parametrize("index", **command_params(COMMANDS))
def test_shell_command_runs_as_written(index, runner):
    check_command(index, runner)
