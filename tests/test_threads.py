"""phri._threads: one thread per pool worker, the physical cores otherwise, overridable."""

import os
import sys

import pytest
import torch

from phri._threads import configure_threads, physical_cores
from phri.cli._apps import run
from phri.errors import PhriInputError

LIBRARY_ENVS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS", "PHRI_THREADS")


@pytest.fixture(autouse=True)
def restore_threads(monkeypatch):
    """Every test leaves torch's thread count and the environment as it found them."""
    for var in LIBRARY_ENVS:
        if var == "NUMBA_NUM_THREADS" and "numba" in sys.modules:
            continue      # numba refuses another value than its launched pool's at the next compile
        monkeypatch.delenv(var, raising=False)
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def test_physical_cores_is_within_the_usable_cpus():
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert 1 <= physical_cores() <= usable


def test_default_is_the_physical_core_count_and_reaches_torch_and_the_environment():
    n = configure_threads()
    assert n == physical_cores() == torch.get_num_threads()
    assert all(os.environ[var] == str(n) for var in LIBRARY_ENVS[:3])
    if "numba" not in sys.modules:                          # once numba is loaded, only set_num_threads changes it
        assert os.environ["NUMBA_NUM_THREADS"] == str(n)


def test_numba_keeps_compiling_after_any_thread_setting():
    """numba re-reads NUMBA_NUM_THREADS at every compile and refuses a value other than its launched pool's:
    configure_threads never changes that variable once numba is loaded (this failed in CI on a doctest)."""
    import numba

    numba.njit(lambda x: x + 1)(1)                         # numba loaded, its pool sized
    before = os.environ.get("NUMBA_NUM_THREADS")
    for n in (1, 3, None):
        configure_threads(n)
        assert os.environ.get("NUMBA_NUM_THREADS") == before
        assert numba.njit(lambda x: x * 2)(2) == 4          # a fresh compile still works


@pytest.mark.parametrize("n", [1, 3])
def test_explicit_count_wins_even_in_a_worker(n):
    assert configure_threads(n, worker=True) == n == torch.get_num_threads()


def test_a_pool_worker_gets_one_thread_whatever_the_environment(monkeypatch):
    monkeypatch.setenv("PHRI_THREADS", "4")
    assert configure_threads(worker=True) == 1 == torch.get_num_threads()


def test_environment_overrides_in_order(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    assert configure_threads() == 2
    monkeypatch.setenv("PHRI_THREADS", "3")
    assert configure_threads() == 3 == torch.get_num_threads()


@pytest.mark.parametrize("bad", [0, -2, "two", True])
def test_bad_count_names_the_field(bad):
    with pytest.raises(PhriInputError, match="threads"):
        configure_threads(bad)


def test_bad_environment_value_names_the_variable(monkeypatch):
    monkeypatch.setenv("PHRI_THREADS", "lots")
    with pytest.raises(PhriInputError, match="PHRI_THREADS"):
        configure_threads()


def test_cli_threads_option_sets_torch(capsys):
    assert run(["--threads", "3", "grinding", "--help"]) == 0
    assert torch.get_num_threads() == 3
    assert run(["--threads", "0", "grinding", "--help"]) == 2
