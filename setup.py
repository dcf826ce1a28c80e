"""Build hook for the two optional compiled kernels: the small dense Riccati solver with the SDRE-HOSMC step
(autopilot/control/_care.c) and the 6-DOF RK4 step (sitl/vehicle/_sixdof.c).

Everything else is configured in pyproject.toml. If the compiler is missing the kernels are skipped and the
numpy/Python paths are used (same algorithms, slower). Each kernel carries the SHA-256 of its C file (the
macro SOURCE_SHA256): configs.kernels refuses, with a warning, a build whose C file has changed since."""
import hashlib
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


class OptionalBuildExt(build_ext):
    """Build C extensions, but never fail the install because of them."""

    def run(self) -> None:
        try:
            super().run()
        except Exception as exc:  # noqa: BLE001 - any compiler problem means: fall back to numpy
            print(f"warning: optional C kernel not built ({exc}); using the numpy path")

    def build_extension(self, ext: Extension) -> None:
        # the source's hash, compiled in: configs.kernels refuses a build that is not of the source in the tree
        digest = hashlib.sha256(Path(ext.sources[0]).read_bytes()).hexdigest()
        macros = [m for m in ext.define_macros if m[0] != "SOURCE_SHA256"]
        ext.define_macros = [*macros, ("SOURCE_SHA256", f'"{digest}"')]
        try:
            super().build_extension(ext)
        except Exception as exc:  # noqa: BLE001
            print(f"warning: optional C kernel {ext.name} not built ({exc}); using the numpy path")


setup(
    ext_modules=[
        Extension(
            "autopilot.control._care",
            sources=["autopilot/control/_care.c"],
            # no silent multiply-add contraction: SdreKernel reproduces the Python/numpy operations bit for bit
            extra_compile_args=["-O2", "-ffp-contract=off"],
            optional=True,
        ),
        Extension(
            "sitl.vehicle._sixdof",
            sources=["sitl/vehicle/_sixdof.c"],
            extra_compile_args=["-O2"],
            optional=True,
        ),
    ],
    cmdclass={"build_ext": OptionalBuildExt},
)
