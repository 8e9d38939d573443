"""Build of the two optional extensions (everything else about the package is in pyproject.toml).

`compliant._native` (native/control.cpp), the compiled control cycle:
header-only C++17 against Pinocchio (the `libpinocchio` wheel's headers),
Eigen (`cmeel-eigen`) and pybind11, all build requirements; it links no
Pinocchio library, so it does not depend on the ABI of the `pin` package
installed beside it.

`compliant._plant` (native/plant.cpp), the cell's physics substeps through
MuJoCo's C API: compiled against the headers of the `mujoco` wheel (a build
requirement); it links no MuJoCo library either (it looks the functions up
in the libmujoco of the installed `mujoco` package at run time) and is used
only when that package is the version whose headers it was built with.

Both are optional: without a C++ compiler the build goes on, `compliant`
runs everything in Python, and `compliant.control.native.WHY_NOT` /
`compliant.sim.substeps.WHY_NOT` say why.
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


def _mujoco_include_dir() -> str | None:
    """The `mujoco` wheel's C headers (mujoco/include), if the package is importable here."""
    try:
        import mujoco
    except ImportError:
        return None
    inc = Path(mujoco.__file__).parent / "include"
    return str(inc) if (inc / "mujoco" / "mujoco.h").is_file() else None


def _extensions() -> list[Extension]:
    if os.environ.get("COMPLIANT_NO_NATIVE"):
        return []
    try:
        import pybind11
    except ImportError:
        return []
    flags = ["-std=c++17", "-O3", "-fvisibility=hidden", "-Wno-deprecated-declarations"]
    plant = []
    mj_inc = _mujoco_include_dir()
    if mj_inc is not None and sys.platform != "win32":  # dlopen / dlsym
        plant.append(Extension(
            "compliant._plant",
            sources=["native/plant.cpp"],
            include_dirs=[pybind11.get_include(), mj_inc],
            define_macros=[("NDEBUG", None)],
            extra_compile_args=flags + ["-pthread"],  # the period's worker thread (Substeps.start)
            extra_link_args=["-pthread"],
            libraries=["dl"] if sys.platform.startswith("linux") else [],
            language="c++",
            optional=True,
        ))
    return plant + [
        Extension(
            "compliant._native",
            sources=["native/control.cpp"],
            include_dirs=[pybind11.get_include(), *_cmeel_include_dirs()],
            define_macros=PINOCCHIO_DEFINES,
            extra_compile_args=flags,
            language="c++",
            optional=True,
        )
    ]


setup(ext_modules=_extensions())
