import os

# One thread per test process: `-n 2` runs two workers on two cores, and a CLI command run in a worker (or as a
# subprocess of one) would otherwise take the physical core count for torch and BLAS (phri._threads): four spinning
# threads on two cores. Set before phri or torch load; test_threads.py clears it where it tests the defaults.
for _var in ("PHRI_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import importlib
import importlib.util

import numpy as np
import pytest

from phri.grinding import GrindingConfig, simulate
from phri.recording import WRENCH_CHANNELS, Recording

#: The slowest test files (their total seconds under --durations=0, 21 Dec 2026): under `-n 2` the workers take them
#: first, so that neither is left alone with a long file at the end while the other has finished (longest
#: processing time first). xdist hands each worker two files to start with (the 1st and 3rd to one, the 2nd and 4th
#: to the other), then the next file to whichever is free. The second command page waits until the README's first
#: training has compiled the context model's kernels (numba, tens of seconds on a clean clone) and finds them in the
#: cache, instead of compiling them at the same moment on the other worker. The other files follow in collection
#: order. `pyproject.toml` sets `--no-loadscope-reorder`: xdist would otherwise order the files by their number of
#: tests.
SLOWEST_FILES = ("test_readme_commands.py", "test_intent_safety.py", "test_models_context.py",
                 "test_intent_closed_loop.py", "test_cli_models.py", "test_docs_your_data.py", "test_models_classifier.py",
                 "test_intent_evaluate.py", "test_experiments.py", "test_online_start_up.py",
                 "test_release_arbiter.py", "test_release_observer.py", "test_cli_recalibrate_detector.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(SLOWEST_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))      # stable: each file's own order kept


#: top-level package -> the phri extra that installs it (pyproject's ``[project.optional-dependencies]``)
OPTIONAL_EXTRAS = {"aeon": "aeon", "onnx": "onnx", "onnxruntime": "onnx", "ray": "ray", "tsfresh": "tsfresh"}


@pytest.fixture()
def optional_module():
    """``optional_module("tsfresh.feature_extraction")`` imports a module of an optional extra.

    The test is skipped only when the extra is not installed (its top-level package is absent), with a reason
    that names the extra. An installed extra that fails to import fails the test, and phri's own modules are
    not accepted here: a broken phri import must fail, never skip.
    """
    def load(name: str):
        top = name.partition(".")[0]
        if top not in OPTIONAL_EXTRAS:
            raise ValueError(f"{name!r} is not a module of an optional extra ({sorted(OPTIONAL_EXTRAS)}); import it directly")
        if importlib.util.find_spec(top) is None:
            extra = OPTIONAL_EXTRAS[top]
            pytest.skip(f"needs the optional extra '{extra}' (pip install 'phri[{extra}]')")
        return importlib.import_module(name)

    return load


@pytest.fixture(autouse=True)
def one_torch_thread():
    """One torch thread: the test networks are tiny, and two threads on a 2-core machine mostly wait."""
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="session")
def grinding_recording() -> Recording:
    """Six simulated passes with the hidden state, shared by the slow-to-build tests."""
    return simulate(GrindingConfig(), n_episodes=6, seed=3, truth=True)


#: The small context network of :func:`tiny_context` (seconds to train; the tests check wiring, not accuracy).
TINY_CONTEXT = {"n_iterations": 30, "hidden_sizes": (8,), "n_threads": 1}


@pytest.fixture(scope="session")
def tiny_context(tmp_path_factory) -> dict:
    """A context model file trained as ``phri train`` would (detector, start-up model, release arbiter and observer)
    on four simulated passes (seed 21), with a tiny network: ``{"rec": the passes, "path": the file}``. Shared by the
    tests of what a context file carries and how the online classifier uses it; a test that changes the model loads
    its own copy (``load_state_model(path)``) and saves it elsewhere."""
    from phri.models.context import fit_context_model

    rec = simulate(n_episodes=4, seed=21)
    path = tmp_path_factory.mktemp("tiny-context") / "ctx.pt"
    fit_context_model(rec, n_per_class=300, model_params=TINY_CONTEXT, seed=0).save(path)
    return {"rec": rec, "path": path}


@pytest.fixture()
def small_recording() -> Recording:
    rng = np.random.default_rng(0)
    n = 60
    labels = np.repeat([0, 1, -1, 2], 15)
    return Recording(rng.normal(size=(n, 6)), 7000.0, WRENCH_CHANNELS, labels=labels, label_names=("a", "b", "c"),
                     episode=np.repeat([0, 1], 30), metadata={"source": "test", "seed": 0, "nested": {"k": [1, 2]}})


@pytest.fixture(scope="session")
def online_files(tmp_path_factory) -> dict:
    """A small LSTM model file (5 ms windows, 7 kHz) and one simulated episode to stream into it, as a recording
    (``"rec"``) and an HDF5 file (``"recording"``); shared by the stream tests (``tests/test_online_stream*.py``,
    ``tests/test_online_session.py``), which only read them."""
    from phri.grinding import window_dataset
    from phri.io import write_recording
    from phri.models import StateModel

    d = tmp_path_factory.mktemp("online")
    rec = simulate(n_episodes=3, seed=0)
    m = StateModel(model="lstm", model_params={"n_iterations": 40, "hidden_size": 8, "dense_size": 8}).fit_windows(
        window_dataset(rec, 5, n_windows=500))
    short = simulate(n_episodes=1, seed=4)
    short = short.episode_recording(0)
    write_recording(short, d / "episode.h5")
    return {"model": m.save(d / "model.pt"), "recording": d / "episode.h5", "rec": short, "dir": d}
