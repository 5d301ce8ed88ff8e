"""The C extensions of balancectl (metadata: pyproject.toml), built by ``pip install -e .`` with the
machine's C compiler: the momentum controller's per-tick linear algebra and World.get_state's
conversion. Each has a Python reference path it is tested against (controller.kernel: python;
World(..., kernel=False)) and taken when the extension could not be built (``optional``: a
machine without a C compiler still installs; tests/test_*_kernel.py fail there, so CI cannot
miss it)."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "balancectl.controllers._momentum_kernel",
            sources=["balancectl/controllers/_momentum_kernel.c"],
            extra_compile_args=["-O2"],
            optional=True,  # no C compiler: a warning, and the Python paths
        ),
        Extension(
            "balancectl.sim._state_kernel",
            sources=["balancectl/sim/_state_kernel.c"],
            extra_compile_args=["-O2"],
            optional=True,  # no C compiler: a warning, and the Python paths
        ),
    ]
)
