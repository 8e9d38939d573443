"""Build of the optional compiled control cycle, `compliant._native` (native/control.cpp).

Everything else about the package is in pyproject.toml. The extension is
header-only C++17 against Pinocchio (the `libpinocchio` wheel's headers),
Eigen (`cmeel-eigen`) and pybind11, all build requirements; it links no
Pinocchio library, so it does not depend on the ABI of the `pin` package
installed beside it. It is optional: without a C++ compiler the build goes
on, `compliant` runs every controller in Python, and
`compliant.control.native.WHY_NOT` says why.
"""

import os
import sys
from pathlib import Path

from setuptools import Extension, setup

# Pinocchio's headers need these (its CMake config exports them as INTERFACE_COMPILE_DEFINITIONS).
PINOCCHIO_DEFINES = [
    ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
    ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
    ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
    ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
    ("NDEBUG", None),
]


def _cmeel_include_dirs() -> list[str]:
    """The cmeel prefixes' include dirs on sys.path that hold pinocchio/ or eigen3/."""
    found = []
    for entry in sys.path:
        inc = Path(entry or ".") / "cmeel.prefix" / "include"
        for sub, add in (("pinocchio", inc), ("eigen3", inc / "eigen3")):
            if (inc / sub).is_dir() and str(add) not in found:
                found.append(str(add))
    for system in ("/usr/include/eigen3",):
        if Path(system).is_dir() and system not in found:
            found.append(system)
    return found


def _extensions() -> list[Extension]:
    if os.environ.get("COMPLIANT_NO_NATIVE"):
        return []
    try:
        import pybind11
    except ImportError:
        return []
    return [
        Extension(
            "compliant._native",
            sources=["native/control.cpp"],
            include_dirs=[pybind11.get_include(), *_cmeel_include_dirs()],
            define_macros=PINOCCHIO_DEFINES,
            extra_compile_args=["-std=c++17", "-O3", "-fvisibility=hidden", "-Wno-deprecated-declarations"],
            language="c++",
            optional=True,
        )
    ]


setup(ext_modules=_extensions())
