"""With this folder on PYTHONPATH, every Python process (pytest workers, the CLI commands the tests run) records
numba's compiles once it imports numba (numba_compile_record). See report.py."""
import importlib
import importlib.abc
import importlib.machinery
import sys


class _AfterNumba(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != "numba":
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None:
            return None
        load = spec.loader.exec_module

        def exec_module(module):
            load(module)
            importlib.import_module("numba_compile_record")

        spec.loader.exec_module = exec_module
        return spec


sys.meta_path.insert(0, _AfterNumba())
