"""The compiled extensions as built: release builds carry no debug information (setup.py's -g0).

With Python's own `-g` the `_native` module was a 156 MB file of DWARF for every Pinocchio and Eigen
template it instantiates (and its build wrote 410 MB of objects); a developer who wants it back builds
with COMPLIANT_DEBUG_NATIVE=1, and this test then expects the debug sections instead.
"""

import importlib
import os
import struct

import pytest

DEBUG_BUILD = bool(os.environ.get("COMPLIANT_DEBUG_NATIVE"))


def section_names(path):
    """The section names of an ELF file (64- or 32-bit, either byte order), read from its header."""
    with open(path, "rb") as f:
        data = f.read()
    assert data[:4] == b"\x7fELF", f"{path} is not an ELF file"
    wide, order = data[4] == 2, "<" if data[5] == 1 else ">"
    if wide:
        shoff, = struct.unpack_from(order + "Q", data, 0x28)
        shentsize, shnum, shstrndx = struct.unpack_from(order + "HHH", data, 0x3A)
        entry, name_at, off_at = order + "IIQQQQ", 0, 4
    else:
        shoff, = struct.unpack_from(order + "I", data, 0x20)
        shentsize, shnum, shstrndx = struct.unpack_from(order + "HHH", data, 0x2E)
        entry, name_at, off_at = order + "IIIIII", 0, 4
    headers = [struct.unpack_from(entry, data, shoff + i * shentsize) for i in range(shnum)]
    strtab = headers[shstrndx][off_at]
    names = []
    for h in headers:
        start = strtab + h[name_at]
        names.append(data[start:data.index(b"\0", start)].decode())
    return names


@pytest.mark.parametrize("module", ["compliant._native", "compliant._plant"])
def test_release_build_has_no_debug_information(module):
    try:
        mod = importlib.import_module(module)
    except ImportError as e:
        pytest.skip(f"{module} is not built ({e})")
    if not mod.__file__.endswith(".so"):
        pytest.skip(f"{module} is not an ELF shared object here")
    debug = [n for n in section_names(mod.__file__) if n.startswith((".debug_", ".zdebug_"))]
    if DEBUG_BUILD:
        assert debug, f"COMPLIANT_DEBUG_NATIVE is set but {mod.__file__} has no debug sections"
    else:
        assert not debug, (f"{mod.__file__} carries debug information ({', '.join(debug)}): built without "
                           "setup.py's -g0 (rebuild it: pip install .)")


def _pyproject():
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    from pathlib import Path

    return tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())


def test_build_takes_mujocos_headers_from_mujoco_core_at_the_runtime_version():
    """native/plant.cpp needs MuJoCo's C headers only: the build environment takes them from `mujoco-core`
    (the `mujoco` package adds its studio, glfw and PyOpenGL to every build), within the run-time
    dependency's bounds, since `_plant` is used only when the built and installed versions are the same."""
    from packaging.requirements import Requirement

    meta = _pyproject()
    build = {r.name: r for r in map(Requirement, meta["build-system"]["requires"])}
    run = {r.name: r for r in map(Requirement, meta["project"]["dependencies"])}
    assert "mujoco" not in build, "build requirement `mujoco` pulls its studio and viewer: require mujoco-core"
    assert "mujoco-core" in build, "no build requirement gives native/plant.cpp MuJoCo's headers"
    assert build["mujoco-core"].specifier == run["mujoco"].specifier, (
        f"build's {build['mujoco-core']} and run time's {run['mujoco']} may resolve different MuJoCo versions")
