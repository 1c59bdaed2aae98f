"""Build of mmnn: the Python package and its one compiled helper.

``mmnn.model._pinocchio_rows`` (mmnn/model/pinocchio_rows.cpp) makes
Pinocchio's calls for many states in one call from Python; it is compiled
against the headers of the Pinocchio wheel in the build environment and
linked to that wheel's libraries, which the installed ``pin`` provides at
run time. It is optional: without a C++ compiler, or with Pinocchio's
headers missing, the build warns and installs the package without it, and
mmnn makes the same calls from Python (the same numbers, more slowly;
``mmnn.model.native_status()`` says which). Set ``MMNN_REQUIRE_NATIVE=1`` to
make a failed build an error instead.
"""

from __future__ import annotations

import os
import sys
import sysconfig
from pathlib import Path

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext

HEADER = Path("include", "pinocchio", "config.hpp")

# Pinocchio's own compile definitions for code using its headers
# (lib/cmake/pinocchio/pinocchioTargets.cmake of the wheel)
PINOCCHIO_DEFINES = [
    ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
    ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
    ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
    ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
    ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
    ("NDEBUG", None),
]


def _cmeel_prefix() -> Path:
    """The ``cmeel.prefix`` directory holding Pinocchio's headers and libraries."""
    places = [*sys.path, sysconfig.get_paths()["purelib"]]
    for entry in places:
        prefix = Path(entry) / "cmeel.prefix"
        if (prefix / HEADER).is_file():
            return prefix
    raise FileNotFoundError(
        "Pinocchio's headers (cmeel.prefix/include/pinocchio) are not in the "
        "build environment; the build needs the 'pin' wheel"
    )


class OptionalBuildExt(build_ext):
    """Build the helper with Pinocchio's flags; warn and go on if it fails."""

    def build_extensions(self):
        """Build each extension; keep only those built (for the copy steps)."""
        self.extensions = [ext for ext in self.extensions if self._build(ext)]

    def _build(self, ext) -> bool:
        """Add Pinocchio's and Eigen's paths, then compile; False if it failed."""
        try:
            prefix = _cmeel_prefix()
            eigen = prefix / "include" / "eigen3"
            if not (eigen / "Eigen" / "Core").is_file():
                raise FileNotFoundError(
                    "Eigen's headers are not in the build environment "
                    "(the build needs the 'cmeel-eigen' wheel)"
                )
            ext.include_dirs += [str(prefix / "include"), str(eigen)]
            ext.library_dirs += [str(prefix / "lib")]
            python = f"{sys.version_info.major}{sys.version_info.minor}"
            ext.libraries += ["pinocchio_default", f"boost_python{python}"]
            self.build_extension(ext)
        except Exception as error:  # a compiler or header problem: build without it
            if os.environ.get("MMNN_REQUIRE_NATIVE") == "1":
                raise
            print(
                f"warning: mmnn's compiled Pinocchio helper was not built ({error}); "
                "mmnn will make the same calls from Python",
                file=sys.stderr,
            )
            return False
        return True


native = Extension(
    "mmnn.model._pinocchio_rows",
    sources=["mmnn/model/pinocchio_rows.cpp"],
    define_macros=PINOCCHIO_DEFINES,
    extra_compile_args=["-std=c++17", "-O2", "-fvisibility=hidden"],
    # the installed pin wheel's libraries, beside mmnn in site-packages;
    # an editable install finds them already loaded by `import pinocchio`
    runtime_library_dirs=["$ORIGIN/../../cmeel.prefix/lib"],
    language="c++",
)

setup(
    packages=[*find_packages(include=["mmnn", "mmnn.*"]), "mmnn._urdf"],
    package_dir={"mmnn._urdf": "urdf"},
    package_data={
        "mmnn._urdf": ["*.urdf"],
        "mmnn": ["scenarios/*.toml", "studies/*.toml"],
    },
    ext_modules=[native],
    cmdclass={"build_ext": OptionalBuildExt},
)
