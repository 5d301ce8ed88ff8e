"""From the momentum controller's settings (balancectl/controllers/momentum_settings.py) to what
its tick reads: the gains of eqs. (11), (15c) and (23) as arrays, the postural form u_0 and the
authors' regularisation of it, and the per-tick code path (the C kernel or the numpy reference).
Split from balancectl/controllers/momentum.py by responsibility; momentum.py re-exports the names."""

from __future__ import annotations

import typing
from dataclasses import dataclass
from typing import Any

import numpy as np

from balancectl.controllers.base import broadcast_gain, required_gain
from balancectl.controllers.momentum_settings import MomentumGainSettings, MomentumSettings
from balancectl.errors import ScenarioError
from balancectl.model.robot import Robot

try:  # the C kernel of the per-tick linear algebra (setup.py builds it; the Python path is the reference)
    from balancectl.controllers import _momentum_kernel
except ImportError:  # pragma: no cover - a source tree without the built extension
    _momentum_kernel = None  # type: ignore[assignment]

KERNELS = ("c", "python")

VARIANTS: tuple[str, ...] = typing.get_args(MomentumSettings.model_fields["variant"].annotation)
# The corrected variant's postural form (MomentumController docstring; classical is always eq. 15c).
POSTURAL_FORMS: tuple[str, ...] = typing.get_args(
    typing.get_args(MomentumSettings.model_fields["postural"].annotation)[0]
)
# Defaults of each authors' form's regularisation: damping eps of Lambda^+ = Lambda^T (Lambda
# Lambda^T + eps 1)^-1, absolute singular-value tolerance of pinv(N M_bar_j, tol) and the identity
# terms c_p, c_d added to the stiffness and damping matrices (MomentumController docstring).
POSTURAL_DEFAULTS = {
    # mex-wholebodymodel 8ba926e (2016-03-08, "updatings for IROS"),
    # matlab-src/torqueBalancing_matlab/StackOfTask_balancing/gainsAndConstraints_SoT.m
    "authors_matlab": {
        "pinv_damping": 5e-6,
        "pinv_tolerance": 1e-8,
        "identity_stiffness": 0.1,
        "identity_damping": 0.1,
    },
    # WBI-Toolbox-controllers, controllers/torqueBalancing/src/balancingController.m with
    # app/robots/icubGazeboSim/gains.m (reg.pinvDamp 0.01, reg.pinvTol 1e-5, reg.impedances 0.1,
    # reg.dampings 0)
    "authors_simulink": {
        "pinv_damping": 0.01,
        "pinv_tolerance": 1e-5,
        "identity_stiffness": 0.1,
        "identity_damping": 0.0,
    },
}
POSTURE_REFERENCES: tuple[str, ...] = typing.get_args(
    MomentumSettings.model_fields["posture_reference"].annotation
)


def choose_kernel(requested: Any, n: int, k: int, module: Any = _momentum_kernel) -> Any | None:
    """The C kernel module for a robot of ``n`` joints on ``k`` feet, or None for the Python path.

    ``requested`` is ``controller.kernel``: None takes the C kernel when it is built and its stack
    buffers hold the robot (``NMAX`` joints, ``KMAX`` feet, _momentum_kernel.c), the Python path
    otherwise; ``c`` for a robot above those limits is an error naming them."""
    kernel = str(requested or ("c" if module is not None else "python"))
    if kernel not in KERNELS:
        raise ControllerSetupError(
            f"controller.kernel: unknown value {kernel!r}; valid: {list(KERNELS)}"
        )
    if kernel == "python":
        return None
    if module is None:
        raise ControllerSetupError(
            "controller.kernel: c, but balancectl.controllers._momentum_kernel is not built "
            "(pip install -e . builds it; or set controller.kernel: python)"
        )
    n_max, k_max = int(module.NMAX), int(module.KMAX)
    if n <= n_max and k <= k_max:
        return module
    if requested is None:
        return None  # a robot the C kernel's buffers do not hold: the Python reference path
    raise ControllerSetupError(
        f"controller.kernel: c holds at most {n_max} joints and {k_max} feet "
        f"(NMAX, KMAX of _momentum_kernel.c); this robot has {n} joints on {k} feet: "
        "set controller.kernel: python"
    )


class ControllerSetupError(ScenarioError):
    """The momentum controller cannot be built from the scenario's controller block."""


# -- gains -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MomentumGains:
    """Gains of eqs. (11), (15c) and (23), as diagonals."""

    K_p: np.ndarray  # (6,) [kd_com (1/s); kp_ang (1/s)]
    K_i: np.ndarray  # (6,) [kp_com (1/s^2); ki_ang (1/s^2)] (eq. 12 zeroes the angular part)
    ki_com: np.ndarray  # (3,) [1/s^3] extra integral of the CoM error (0: none, as in the paper)
    kp_postural: np.ndarray  # (n,) [N m/rad]   classical K_p^j
    kd_postural: np.ndarray | None  # (n,) [N m s/rad] classical K_d^j; None: critical (reset)
    kbar_p: np.ndarray  # (n,) [1/s^2] corrected Kbar_p
    kbar_d: np.ndarray  # (n,) [1/s]   corrected Kbar_d


def resolve_gains(robot: Robot, gains: MomentumGainSettings, variant: str) -> MomentumGains:
    """The resolved gain block (robot defaults + scenario, each a scalar, list or joint-name
    mapping) as arrays. Absent dampings: kd_com = 2 sqrt(kp_com), kbar_d = 2 sqrt(kbar_p)
    (critical damping), kd_postural = 2 sqrt(kp_postural * diag M_bar_j(q_j^d)) set at reset
    (critical per joint)."""
    n, names = robot.n, robot.config.joints

    def optional(key: str, size: int) -> np.ndarray | None:
        value = getattr(gains, key)
        if value is None:
            return None
        return broadcast_gain(
            value, size, names if size == n else None, what=f"controller.gains.{key}"
        )

    def required(key: str, size: int) -> np.ndarray:
        return required_gain(
            gains, key, size, robot.config.name, "momentum", names if size == n else None
        )

    kp_com = required("kp_com", 3)
    kbar_p = required("kbar_p", n)
    kd_com = optional("kd_com", 3)
    ki_com = optional("ki_com", 3)
    ki_ang = optional("ki_ang", 3)
    kbar_d = optional("kbar_d", n)
    return MomentumGains(
        K_p=np.concatenate(
            [2.0 * np.sqrt(kp_com) if kd_com is None else kd_com, required("kp_ang", 3)]
        ),
        K_i=np.concatenate(
            [kp_com, np.zeros(3) if (ki_ang is None or variant == "classical") else ki_ang]
        ),
        ki_com=np.zeros(3) if ki_com is None else ki_com,
        kp_postural=required("kp_postural", n),
        kd_postural=optional("kd_postural", n),
        kbar_p=kbar_p,
        kbar_d=2.0 * np.sqrt(kbar_p) if kbar_d is None else kbar_d,
    )


def postural_form(settings: MomentumSettings) -> str:
    """The postural term u_0 the controller uses: eq. (15c)'s (``diagonal``) for the classical
    variant whatever ``postural`` says (the option is the corrected variant's), else
    ``postural``, null meaning ``paper`` (eq. 23 as printed)."""
    if settings.variant == "classical":
        return "diagonal"
    return settings.postural if settings.postural is not None else "paper"


def postural_regularization(settings: MomentumSettings, form: str) -> dict[str, float]:
    """eps, tol, c_p, c_d of an ``authors_*`` postural ``form``: the scenario's
    ``postural_regularization`` where it sets them, the form's :data:`POSTURAL_DEFAULTS` where
    it leaves them null; empty for the forms that have none."""
    if form not in POSTURAL_DEFAULTS:
        return {}
    given = settings.postural_regularization
    out = {}
    for key, default in POSTURAL_DEFAULTS[form].items():
        value = getattr(given, key)
        out[key] = float(default if value is None else value)
    return out
