"""The C extensions of balancectl (metadata: pyproject.toml), built by ``pip install -e .`` with the
machine's C compiler: the momentum controller's per-tick linear algebra and World.get_state's
conversion. Each has a Python reference path it is tested against (controller.kernel: python;
World(..., kernel=False)) and taken when the extension could not be built (``optional``: a
machine without a C compiler still installs; tests/test_*_kernel.py fail there, so CI cannot
miss it)."""

from setuptools import Extension, setup


def _extension(module: str, source: str) -> Extension:
    # optional: no C compiler gives a warning, and the Python paths run
    return Extension(
        module,
        sources=[source],
        depends=["balancectl/_buffers.h"],
        extra_compile_args=["-O2"],
        optional=True,
    )


setup(
    ext_modules=[
        _extension(
            "balancectl.controllers._momentum_kernel", "balancectl/controllers/_momentum_kernel.c"
        ),
        _extension("balancectl.sim._state_kernel", "balancectl/sim/_state_kernel.c"),
    ]
)
