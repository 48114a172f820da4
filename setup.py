"""The build of cutfem's optional C extension, the compiled cutting kernel.

Everything else is declared in pyproject.toml. The extension is optional: where it cannot be
built (no C compiler), the install goes on, and cutfem refines with its pure-Python exact path
and says so in one warning at the first cut (:mod:`cutfem.cutting.compiled`).
"""

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

SOURCES = ("module", "kern", "pieces", "cells", "volume", "state", "glue", "boxes")


class BuildExt(build_ext):
    """Compiler flags the kernel's certified float filters rely on: every operation rounded
    once to nearest (no contraction into fused multiply-adds, no fast-math reordering)."""

    def build_extensions(self):
        msvc = self.compiler.compiler_type == "msvc"
        flags = ["/fp:precise"] if msvc else ["-O2", "-ffp-contract=off", "-fno-fast-math",
                                              "-pthread"]
        for ext in self.extensions:
            ext.extra_compile_args = [*flags, *ext.extra_compile_args]
            if not msvc:                          # the refinement's threads (module.c)
                ext.extra_link_args = ["-pthread", *ext.extra_link_args]
        super().build_extensions()


setup(
    ext_modules=[Extension("cutfem.geometry.ckernel",
                           [f"src/ckernel/{name}.c" for name in SOURCES],
                           depends=["src/ckernel/ck.h"], optional=True)],
    cmdclass={"build_ext": BuildExt},
)
