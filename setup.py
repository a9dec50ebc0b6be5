"""Build hooks for the optional compiled accelerators; everything else is in pyproject.toml.

Each entry of COMPILED is a Cython module with a pure-Python equivalent in the package: when Cython
or a C compiler is missing, or the build of a module fails, the install goes on without it and rmm
runs the pure-Python code (`rmm --version` says which reader is in use). RMM_PURE_PYTHON=1 at
build time skips the compilation.
"""

import os

from setuptools import Extension, setup

# (import name, Cython source): add one line per compiled module
COMPILED = [
    ("rmm.cdm._kvn_fast", "src/rmm/cdm/_kvn_fast.pyx"),
    ("rmm.cdm._xmlwalk", "src/rmm/cdm/_xmlwalk.pyx"),   # cimports lxml: built only with lxml
    ("rmm.cdm._xml_fast", "src/rmm/cdm/_xml_fast.pyx"),  # the two above included, lxml too
    ("rmm.risk._nc3d_fast", "src/rmm/risk/_nc3d_fast.pyx"),  # nc3d's thin-axis sphere sum
]


def include_dirs(name: str) -> list[str] | None:
    """Extra include directories of a module, or None when it cannot be built here."""
    if name not in ("rmm.cdm._xmlwalk", "rmm.cdm._xml_fast"):
        return []
    try:
        import lxml  # its .pxd declarations and the libxml2 headers it ships
    except ImportError:
        print(f"rmm: lxml is not importable at build time: {name} not compiled")
        return None
    return lxml.get_include()


def extensions() -> list[Extension]:
    if os.environ.get("RMM_PURE_PYTHON", "") not in ("", "0"):
        print("rmm: RMM_PURE_PYTHON is set: no compiled modules")
        return []
    try:
        from Cython.Build import cythonize
    except ImportError:
        print("rmm: Cython is not installed: no compiled modules (pure Python)")
        return []
    modules = [Extension(name, [source], include_dirs=dirs, extra_compile_args=["-O3"])
               for name, source in COMPILED if (dirs := include_dirs(name)) is not None]
    built = cythonize(modules, language_level=3, quiet=True,
                      compiler_directives={"boundscheck": False, "wraparound": False})
    for ext in built:
        ext.optional = True  # a failed compile (no C compiler) is a warning, not a failed install
    return built


setup(ext_modules=extensions())
