"""Build of the two optional extensions (everything else about the package is in pyproject.toml).

`compliant._native` (native/control*.cpp), the compiled control cycle:
header-only C++17 against Pinocchio (the `libpinocchio` wheel's headers),
Eigen (`cmeel-eigen`) and pybind11, all build requirements; it links no
Pinocchio library, so it does not depend on the ABI of the `pin` package
installed beside it.

`compliant._plant` (native/plant.cpp), the cell's physics substeps through
MuJoCo's C API: compiled against the headers of the `mujoco-core` wheel (a
build requirement: the part of the `mujoco` package that holds MuJoCo's
library and headers, without its studio and viewer); it links no MuJoCo library either (it looks the functions up
in the libmujoco of the installed `mujoco` package at run time) and is used
only when that package is the version whose headers it was built with.

Both are optional: without a C++ compiler the build goes on, `compliant`
runs everything in Python, and `compliant.control.native.WHY_NOT` /
`compliant.sim.substeps.WHY_NOT` say why. (CI sets COMPLIANT_REQUIRE_NATIVE=1
so that the tests fail instead of skipping when one is missing.)

How they are built (`build_ext` below): every source of both extensions is
compiled at once, one compiler per core (os.cpu_count(); `-j N` or the
COMPLIANT_BUILD_JOBS variable to change it), longest first, then each extension
is linked. `_native` is three units (native/control.hpp says which holds what)
so that the Pinocchio one compiles beside the others. Release builds carry no
debug information (`-g0` after the `-g` of Python's own CFLAGS: with it the
old single control unit's object was 259 MB instead of 2.4 MB and took 1.8x
the CPU time and 9.1 GB of memory); set
COMPLIANT_DEBUG_NATIVE=1 to build with `-g` for a debugger, e.g.
`COMPLIANT_DEBUG_NATIVE=1 pip install -e .`. COMPLIANT_BUILD_TIMES=FILE writes
each compile and link command's wall and CPU time there as JSON
(benchmarks/bench_install.py reads it).
"""

import importlib.util
import json
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext as _build_ext
from setuptools.errors import ExecError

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
    """MuJoCo's C headers (mujoco/include, from the `mujoco-core` wheel), if the package is installed here.

    Found without importing mujoco (its bindings and NumPy would cost each of pip's three calls of this
    file a second or so).
    """
    spec = importlib.util.find_spec("mujoco")
    if spec is None or not spec.submodule_search_locations:
        return None
    for folder in spec.submodule_search_locations:
        inc = Path(folder) / "include"
        if (inc / "mujoco" / "mujoco.h").is_file():
            return str(inc)
    return None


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
    return [  # _native first: its Pinocchio unit is the longest compile, so it starts first (build_ext)
        Extension(
            "compliant._native",
            sources=["native/control_terms.cpp", "native/control_laws.cpp", "native/control.cpp"],
            depends=["native/control.hpp"],
            include_dirs=[pybind11.get_include(), *_cmeel_include_dirs()],
            define_macros=PINOCCHIO_DEFINES,
            extra_compile_args=flags,
            language="c++",
            optional=True,
        )
    ] + plant


class build_ext(_build_ext):
    """Compiles every source of every extension in parallel, then links each one as setuptools does.

    The compile results are handed to setuptools' own build_extension (through self.compiler.compile), so
    its up-to-date check, link step and `optional=True` handling (a failed optional extension is skipped
    with a warning) are the stock ones.
    """

    def build_extensions(self):
        self.check_extensions_list(self.extensions)
        unix = self.compiler.compiler_type == "unix"
        debug_info = bool(os.environ.get("COMPLIANT_DEBUG_NATIVE"))
        for ext in self.extensions:
            if unix:  # the last -g flag wins over the -g in Python's CFLAGS
                ext.extra_compile_args = [*(ext.extra_compile_args or []), "-g" if debug_info else "-g0"]
        self._times = [] if os.environ.get("COMPLIANT_BUILD_TIMES") else None
        self._tag = threading.local()
        self._stock_compile = self.compiler.compile
        if self._times is not None and hasattr(os, "wait4"):  # the compiler's subprocess runner, timed
            # setuptools >= 80's compilers run commands through call() (subprocess errors), older ones spawn()
            runner = "call" if callable(getattr(self.compiler, "call", None)) else "spawn"
            setattr(self.compiler, runner, lambda cmd, **kw: self._timed_run(cmd, runner == "call", **kw))
        jobs = _jobs(self.parallel)
        todo = [(ext, src) for ext in self.extensions if self._stale(ext) for src in ext.sources]
        with ThreadPoolExecutor(max_workers=max(1, min(jobs, len(todo) or 1))) as pool:
            futures = [(ext.name, src, pool.submit(self._compile_one, ext, src)) for ext, src in todo]
        self._compiled = {}
        for name, src, fut in futures:
            self._compiled.setdefault(name, {})[os.path.normpath(src)] = fut
        self.parallel = None  # the link phase: serial, through setuptools' own loop and error filter
        try:
            super().build_extensions()
        finally:
            self.compiler.compile = self._stock_compile
            if self._times:  # (a later build_ext with nothing to do leaves the file as it is)
                Path(os.environ["COMPLIANT_BUILD_TIMES"]).write_text(
                    json.dumps({"jobs": jobs, "debug_info": debug_info, "commands": self._times}, indent=1))

    def _stale(self, ext):
        try:  # setuptools' own up-to-date test, as its build_extension makes it
            from setuptools.modified import newer_group  # noqa: PLC0415
        except ImportError:  # setuptools < 69
            from setuptools.dep_util import newer_group  # noqa: PLC0415
        depends = list(ext.sources) + list(ext.depends)
        return self.force or newer_group(depends, self.get_ext_fullpath(ext.name), "newer")

    def _compile_one(self, ext, src):
        self._tag.what = (ext.name, src)
        macros = list(ext.define_macros) + [(undef,) for undef in ext.undef_macros]
        return self._stock_compile([src], output_dir=self.build_temp, macros=macros, include_dirs=ext.include_dirs,
                                   debug=self.debug, extra_postargs=ext.extra_compile_args or [],
                                   depends=ext.depends)

    def build_extension(self, ext):
        done = getattr(self, "_compiled", {}).get(ext.name)
        self._tag.what = (ext.name, "link")
        if done is None:  # up to date (setuptools skips it) or not compiled here
            return super().build_extension(ext)

        def compiled(sources, **_):  # the objects compiled above, in the order asked; a compile error re-raised
            return [obj for src in sources for obj in done[os.path.normpath(src)].result()]

        self.compiler.compile = compiled
        try:
            super().build_extension(ext)
        finally:
            self.compiler.compile = self._stock_compile

    def _timed_run(self, cmd, call_errors, env=None, **_):
        """Run a compile or link command as the compiler would, recording its wall and CPU time (wait4).

        Only with COMPLIANT_BUILD_TIMES set (benchmarks/bench_install.py); a failure raises what the stock
        runner raises (CalledProcessError from call(), ExecError from spawn()), which build_ext turns into
        a CompileError / LinkError as usual.
        """
        t0 = time.perf_counter()
        try:
            proc = subprocess.Popen(cmd, env=env)
        except OSError as exc:
            if call_errors:
                raise
            raise ExecError(f"command {cmd[0]!r} failed: {exc}") from exc
        _, status, ru = os.wait4(proc.pid, 0)
        proc.returncode = rc = os.waitstatus_to_exitcode(status)
        ext, what = getattr(self._tag, "what", ("?", "?"))
        self._times.append({"extension": ext, "step": what, "wall_s": round(time.perf_counter() - t0, 3),
                            "cpu_s": round(ru.ru_utime + ru.ru_stime, 3), "max_rss_kb": ru.ru_maxrss,
                            "returncode": rc, "start_s": round(t0, 3)})
        if rc != 0:
            if call_errors:
                raise subprocess.CalledProcessError(rc, cmd)
            raise ExecError(f"command {cmd[0]!r} failed with exit code {rc}")


def _jobs(parallel) -> int:
    """Parallel compiles: `build_ext -j N`, else COMPLIANT_BUILD_JOBS, else one per core."""
    if parallel not in (None, False, True):
        return int(parallel)
    env = os.environ.get("COMPLIANT_BUILD_JOBS")
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            raise SystemExit(f"COMPLIANT_BUILD_JOBS={env!r}: must be a whole number of parallel compiles") from None
    return os.cpu_count() or 1


setup(ext_modules=_extensions(), cmdclass={"build_ext": build_ext})
