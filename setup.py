"""Build of pd-ilc's one C++ extension, ``pd_ilc.sim._kernel`` (everything else: pyproject.toml).

The extension is the step loops of one trial (RODAS3, Rodas4P2, Dopri5, BDF; the arm's
sampled loop) on Pinocchio's C++ API and the lifted model of a trial, in translation units
by concern under ``pd_ilc/_native/`` (SOURCES below): ``bindings.cpp`` (pybind11: the
module's Python interface), ``dynamics.cpp`` (everything that includes Pinocchio, behind
``dynamics.hpp``), ``lifted.cpp`` (the lifted model, behind ``lifted.hpp``),
``lifted_sampled.cpp`` (that of the sampled loop, ``lifted_sampled.hpp``), ``trial.cpp``
(the skeleton every method shares, ``trial.hpp``), ``free_steps.cpp`` (the driver of the
free-step methods, ``free_steps.hpp``), ``rosenbrock.cpp`` (RODAS3 and Rodas4P2),
``dopri5.cpp`` (its tableau in ``dopri5.hpp``), ``bdf.cpp`` and ``sampled.cpp`` (the arm's
sampled joint loop, ``sampled.hpp``); all but the first two are Eigen only. No compile holds
both Pinocchio and pybind11 (each peaks under 1 GB; as one file they took 1.45 GB). They
compile one after the other, so the build's peak memory is the largest of them (about
0.85 GB, for ``lifted.cpp`` and ``dynamics.cpp``); ``PD_ILC_BUILD_JOBS=2`` compiles two at
once (faster, but the peaks add up). The extension compiles against the headers of the ``pin``
and ``cmeel-eigen`` wheels in the build environment (``[build-system] requires``), found
under their ``cmeel.prefix``, and links ``libpinocchio_default`` by soname, without an
rpath into the (temporary) build environment: at run time pd-ilc imports ``pinocchio``
first, which has loaded the library, and the dynamic loader reuses it. (An rpath
``$ORIGIN/../../cmeel.prefix/lib``, from ``site-packages/pd_ilc/sim/``, is added for regular
installs next to ``pin``.)

The build is optional: without a compiler or the headers pd-ilc installs without it and
runs the NumPy integrator (``Rodas3(backend="auto")`` then says ``python``), and
``tests/sim/test_native.py`` fails, so CI shows that the extension did not build.
Set ``PD_ILC_NO_NATIVE=1`` to skip it on purpose.
"""

from __future__ import annotations

import importlib.util
import os
import site
import sys
import sysconfig
import warnings
from pathlib import Path

from setuptools import Extension, setup

# The translation units (pd_ilc/_native/NAME.cpp), in the order they compile.
SOURCES = (
    "bindings",
    "dynamics",
    "lifted",
    "lifted_sampled",
    "trial",
    "free_steps",
    "rosenbrock",
    "dopri5",
    "bdf",
    "sampled",
)
HEADERS = ("dynamics", "lifted", "lifted_sampled", "trial", "free_steps", "dopri5", "sampled")

DEFINES = [
    ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
    ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
    ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
    ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
    ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
]


def _cmeel_prefixes() -> list[Path]:
    """Every ``cmeel.prefix`` directory of the running (build) environment."""
    roots: list[str] = list(sys.path)
    roots += site.getsitepackages() if hasattr(site, "getsitepackages") else []
    roots += [sysconfig.get_paths()[k] for k in ("purelib", "platlib")]
    found: list[Path] = []
    for name in ("pinocchio", "cmeel", "pybind11"):
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.origin:
            path = Path(spec.origin).resolve()
            for parent in path.parents:
                if parent.name == "cmeel.prefix":
                    found.append(parent)
                roots.append(str(parent))
    for root in roots:
        candidate = Path(root) / "cmeel.prefix"
        if candidate.is_dir():
            found.append(candidate.resolve())
    unique: list[Path] = []
    for p in found:
        if p not in unique:
            unique.append(p)
    return unique


def _first(prefixes: list[Path], relative: str) -> Path | None:
    for p in prefixes:
        if (p / relative).exists():
            return p
    return None


def _extensions() -> list[Extension]:
    if os.environ.get("PD_ILC_NO_NATIVE"):
        return []
    try:
        import pybind11
    except ImportError:
        warnings.warn("pybind11 is missing: pd_ilc.sim._kernel is not built", stacklevel=1)
        return []
    from pybind11.setup_helpers import ParallelCompile

    # PD_ILC_BUILD_JOBS=2: two sources at once (default 1: one after the other).
    ParallelCompile("PD_ILC_BUILD_JOBS", default=1).install()
    prefixes = _cmeel_prefixes()
    pin = _first(prefixes, "include/pinocchio/multibody.hpp")
    eigen = _first(prefixes, "include/eigen3/Eigen/Core")
    lib = _first(prefixes, "lib/libpinocchio_default.so")
    boost = _first(prefixes, "include/boost/version.hpp")
    if pin is None or eigen is None or lib is None or boost is None:
        warnings.warn(
            "Pinocchio/Eigen/Boost headers or libpinocchio_default not found under "
            f"{[str(p) for p in prefixes]}: pd_ilc.sim._kernel is not built",
            stacklevel=1,
        )
        return []
    libdirs = [str(lib / "lib")]
    return [
        Extension(
            "pd_ilc.sim._kernel",
            sources=[f"pd_ilc/_native/{name}.cpp" for name in SOURCES],
            depends=[f"pd_ilc/_native/{name}.hpp" for name in HEADERS],
            include_dirs=[
                pybind11.get_include(),
                str(pin / "include"),
                str(boost / "include"),
                str(eigen / "include" / "eigen3"),
            ],
            define_macros=DEFINES,
            library_dirs=sorted(set(libdirs)),
            libraries=["pinocchio_default"],
            extra_compile_args=[
                "-std=c++17",
                "-O2",
                "-g0",
                "-fvisibility=hidden",
                "-Wno-deprecated-declarations",
            ],
            extra_link_args=["-Wl,-rpath,$ORIGIN/../../cmeel.prefix/lib"],
            language="c++",
            optional=True,
        )
    ]


setup(ext_modules=_extensions())
