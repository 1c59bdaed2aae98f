"""The compiled kernels and their cache (:mod:`mmnn._jit`).

numba alone validates a cached kernel against its own source file only, so
a kernel that calls a kernel of another module would keep the old callee's
machine code after that module is edited. mmnn's kernels are stamped with
the sources of every kernel module they can reach; these tests hold that a
cached kernel is recompiled when a kernel it calls elsewhere changes.
"""

from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys
import textwrap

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


def test_every_kernel_is_cached_with_the_sources_it_calls():
    """Each kernel's cache locator stamps it with its callees' modules too."""
    from mmnn._jit import KernelLocator, kernel_sources

    for module, name, dispatcher in _kernels():
        sources = kernel_sources(dispatcher.py_func)
        for called in dispatcher.py_func.__code__.co_names:
            target = dispatcher.py_func.__globals__.get(called)
            if isinstance(target, CPUDispatcher):
                callee = importlib.import_module(target.py_func.__module__)
                assert callee.__file__ in sources, (module, name, called)
        locator = dispatcher._cache._impl.locator
        assert isinstance(locator, KernelLocator), (module, name, type(locator))


def test_a_cached_kernel_follows_an_edit_of_a_kernel_it_calls(tmp_path):
    """Compile and cache g (calls f of another module); edit f; a new process sees it.

    Without the stamp of f's module, the second process would load g's
    cached machine code with the old f inlined.
    """

    def write(offset: float) -> None:
        (tmp_path / "callee_mod.py").write_text(
            "from mmnn._jit import kernel\n\n\n@kernel\ndef f(x):\n"
            f"    return x + {offset}\n"
        )

    write(1.0)
    (tmp_path / "caller_mod.py").write_text(
        "from mmnn._jit import kernel\nfrom callee_mod import f\n\n\n"
        "@kernel\ndef g(x):\n    return 2.0 * f(x)\n"
    )
    run = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        from caller_mod import g
        print(g(1.0))
        """
    )

    def value() -> float:
        done = subprocess.run(
            [sys.executable, "-c", run], capture_output=True, text=True, check=True
        )
        return float(done.stdout.strip().splitlines()[-1])

    assert value() == 4.0
    assert list((tmp_path / "__pycache__").glob("caller_mod.g-*.nbi"))  # cached
    write(2.0)
    assert value() == 6.0
