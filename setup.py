"""The C extensions of balancectl (metadata: pyproject.toml), built by ``pip install -e .`` with the
machine's C compiler: the momentum controller's per-tick linear algebra, World.get_state's
conversion and PyBulletPlant's plant I/O through Bullet's client C API. Each has a Python
reference path it is tested against (controller.kernel: python; World(..., kernel=False);
PyBulletPlant(..., capi=False)) and taken when the extension could not be built (``optional``: a
machine without a C compiler still installs; tests/test_*_kernel.py fail there, so CI cannot
miss it).

``models/`` and ``scenarios/`` (the robot YAMLs and the paper scenarios, edited in place in a
checkout) are copied into the built package as ``balancectl/models`` and ``balancectl/scenarios``,
so that an installed wheel finds them (balancectl/paths.py); an editable install reads them where
they are."""

from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_py import build_py as _build_py

DATA_DIRS = ("models", "scenarios")  # <checkout>/NAME -> balancectl/NAME in a wheel


class build_py(_build_py):
    """build_py that also copies the YAML files of DATA_DIRS into the built package."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads <checkout>/models and scenarios in place
        for name in DATA_DIRS:
            for src in sorted(Path(name).rglob("*.yaml")):
                dst = Path(self.build_lib, "balancectl", src)
                self.mkpath(str(dst.parent))
                self.copy_file(str(src), str(dst))


def _extension(module: str, source: str, flags: tuple[str, ...] = (), **kw: list[str]) -> Extension:
    # optional: no C compiler gives a warning, and the Python paths run
    return Extension(
        module,
        sources=[source],
        depends=["balancectl/_buffers.h", "balancectl/sim/_state_convert.h"],
        # -ffp-contract=off: no fused multiply-adds anywhere (aarch64, -march=native): each C
        # path's sums in its Python reference's order, hence its bits where a test expects them.
        # -O3 (Python's own default) vectorises the independent loops only: without -ffast-math
        # no sum is reordered, so the bits are -O2's (the momentum core: ~21 -> ~16 us a tick)
        extra_compile_args=["-O3", "-ffp-contract=off", *flags],
        optional=True,
        **kw,
    )


setup(
    cmdclass={"build_py": build_py},
    ext_modules=[
        _extension(
            "balancectl.controllers._momentum_kernel", "balancectl/controllers/_momentum_kernel.c"
        ),
        _extension("balancectl.sim._state_kernel", "balancectl/sim/_state_kernel.c"),
        # PyBulletPlant's plant I/O through Bullet's client C API (sim/bullet_capi.py)
        _extension(
            "balancectl.sim._bullet_capi", "balancectl/sim/_bullet_capi.c", libraries=["dl"]
        ),
    ],
)
