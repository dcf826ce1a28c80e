"""Build hook for the two optional compiled kernels: the small dense Riccati solver with the SDRE-HOSMC step
(autopilot/control/_care.c) and the 6-DOF RK4 step (sitl/vehicle/_sixdof.c).

Everything else is configured in pyproject.toml. If the compiler is missing the kernels are skipped and the
numpy/Python paths are used (same algorithms, slower)."""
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
