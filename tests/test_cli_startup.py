"""``phri --help`` stays light: building the command line loads none of the heavy libraries."""

import subprocess
import sys

HEAVY = ("torch", "numba", "sklearn", "matplotlib", "h5py", "scipy")


def test_building_the_cli_imports_no_heavy_library():
    code = ("import sys, phri.cli; heavy = [m for m in %r if m in sys.modules]; print(','.join(heavy))" % (HEAVY,))
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.strip()
    assert out == "", f"importing phri.cli loaded {out}"


def test_lazy_top_level_names_resolve():
    import phri

    assert phri.Recording.__name__ == "Recording" and callable(phri.episode_split)
    assert "make_windows" in dir(phri)


def test_top_level_help_reads_no_model_registry():
    """``phri --help`` lists first lines only: the model kinds (torch) are read for ``phri train --help`` alone."""
    code = ("import sys; from phri.cli import run; run(['--help']); run(['stream', '--help']); "
            "heavy = [m for m in %r if m in sys.modules]; print('heavy=' + ','.join(heavy), file=sys.stderr)" % (HEAVY,))
    err = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stderr.strip()
    assert err.splitlines()[-1] == "heavy=", f"phri --help / phri stream --help loaded {err}"


def test_every_help_lists_the_registries_without_torch():
    """``phri train --help`` lists the model kinds by name (``phri.models.registry.BUILT_IN_KINDS``): neither
    torch nor scikit-learn is imported for it, nor for any other command's help."""
    code = ("import sys; from phri.cli import run; run(['train', '--help']); run(['record', '--help']); "
            "heavy = [m for m in %r if m in sys.modules]; print('heavy=' + ','.join(heavy), file=sys.stderr)" % (HEAVY,))
    result = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert result.stderr.strip().splitlines()[-1] == "heavy=", f"phri train --help loaded {result.stderr}"
    assert "lstm, lstm-fcn, raw-lstm" in " ".join(result.stdout.replace("│", " ").split())


def test_the_built_in_kinds_declared_facts_match_the_kinds():
    from phri.models import model_kind
    from phri.models.registry import BUILT_IN_KINDS

    for name, (target, savable) in BUILT_IN_KINDS.items():
        kind = model_kind(name)                     # imports phri.models.kinds
        assert kind.name == name and kind.savable == savable, name
        module, attr = target.split(":")
        assert getattr(sys.modules[module], attr) is kind
