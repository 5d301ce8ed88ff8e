"""The C extension of balancectl (metadata: pyproject.toml). ``pip install -e .`` builds it with the
machine's C compiler; balancectl.controllers.momentum falls back to its numpy path (the reference)
only when ``controller.kernel: python`` is set, and says so when the extension is missing."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "balancectl.controllers._momentum_kernel",
            sources=["balancectl/controllers/_momentum_kernel.c"],
            extra_compile_args=["-O2"],
        )
    ]
)
