"""Where the compiled kernels live (:mod:`mmnn._jit`).

numba validates a cached kernel against its own source file only, so a
kernel that calls a kernel defined in another module would keep the old
callee's machine code after that module is edited. Every kernel must
therefore call only kernels of its own module.
"""

from __future__ import annotations

import importlib
import pkgutil

from numba.core.registry import CPUDispatcher

import mmnn


def _kernels():
    for info in pkgutil.walk_packages(mmnn.__path__, "mmnn."):
        if info.name.endswith("__main__"):  # runs the command line
            continue
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == (
                module.__name__
            ):
                yield module.__name__, name, value


def test_the_package_has_compiled_kernels():
    names = {name for _, name, _ in _kernels()}
    assert {"gaussians", "solve_square", "rk4_stage", "gather_inputs"} <= names


def test_kernels_call_only_kernels_of_their_own_module():
    crossing = []
    for module, name, dispatcher in _kernels():
        func = dispatcher.py_func
        for called in func.__code__.co_names:
            target = func.__globals__.get(called)
            if isinstance(target, CPUDispatcher):
                if target.py_func.__module__ != module:
                    crossing.append(f"{module}.{name} -> {target.py_func.__module__}")
    assert not crossing, crossing
