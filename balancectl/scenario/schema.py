"""The scenario schema: pydantic models of one balance experiment, and the errors they produce.

Every model forbids unknown keys. Validators raise ``PydanticCustomError("scenario", ...)`` with
finished human text (and optionally a sub-``key``), which ``balancectl.scenario.loader`` turns into
``file:line key: message`` issues.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationInfo,
    WithJsonSchema,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from balancectl.errors import ScenarioError, UnknownNameError
from balancectl.paths import available_robots, models_dir

# A ratio of rates (physics steps per control or log tick) counts as whole within this. [-]
RATE_RATIO_TOL = 1e-9


@dataclass(frozen=True)
class ScenarioIssue:
    """One problem of a scenario: where (``file``, ``line``; ``--set`` for an override), the dotted
    ``key`` and a human ``message``."""

    file: str | None
    line: int | None
    key: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.file and self.line else (self.file or "")
        head = " ".join(part for part in (where, self.key) if part)
        return f"{head}: {self.message}" if head else self.message


class InvalidScenarioError(ScenarioError):
    """A scenario is invalid; ``issues`` lists every problem found, one per line of the message."""

    def __init__(self, issues: Sequence[ScenarioIssue]) -> None:
        self.issues = list(issues)
        super().__init__("\n".join(str(issue) for issue in self.issues))


def show(value: Any, limit: int = 200) -> str:
    """``value`` written as in YAML (``true``, ``null``, ``[50, -1]``), strings quoted; cut to
    about ``limit`` characters (``...``), without writing out what is cut."""
    text = _show(value, limit)
    return text if len(text) <= limit else text[:limit] + "..."


def _show(value: Any, limit: int) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, (list, tuple, dict)):
        items = value.items() if isinstance(value, dict) else value
        parts: list[str] = []
        used = 0
        for item in items:
            if used > limit:
                parts.append("...")
                break
            if isinstance(value, dict):
                k, v = item
                part = f"{k}: {_show(v, limit - used)}"
            else:
                part = _show(item, limit - used)
            parts.append(part)
            used += len(part) + 2
        open_, close = ("{", "}") if isinstance(value, dict) else ("[", "]")
        return open_ + ", ".join(parts) + close
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if math.isnan(value) else ("-.inf" if value < 0 else ".inf")
    text = repr(value)
    return text if len(text) <= limit else text[: max(limit, 0)] + "..."


def fail(message: str, key: str | None = None) -> PydanticCustomError:
    """A validation error with finished text; ``key`` (dotted) is appended to the error's path."""
    return PydanticCustomError("scenario", "{message}", {"message": message, "key": key})


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _number(value: Any) -> float:
    if not _is_number(value):
        raise fail(f"expected a number, got {show(value)}")
    return float(value)


def _integer(value: Any) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise fail(f"expected an integer, got {show(value)}")
    return value


def _boolean(value: Any) -> bool:
    if not isinstance(value, bool):
        raise fail(f"expected true or false, got {show(value)}")
    return value


def _vec3(value: Any) -> list[float]:
    if not (isinstance(value, list) and len(value) == 3 and all(map(_is_number, value))):
        raise fail(f"expected 3 finite numbers [x, y, z], got {show(value)}")
    return [float(v) for v in value]


Number = Annotated[float, BeforeValidator(_number)]
Positive = Annotated[float, Field(gt=0), BeforeValidator(_number)]
Integer = Annotated[int, BeforeValidator(_integer)]
Boolean = Annotated[bool, BeforeValidator(_boolean)]
Vec3 = Annotated[list[float], BeforeValidator(_vec3), Field(min_length=3, max_length=3)]


def _gain_validator(n: int | None, allow_zero: bool) -> Callable[[Any], Any]:
    """Check a gain: a scalar (broadcast), a list of ``n`` numbers (any length if ``n`` is None,
    checked later by ``check_length``), or, for ``n`` None, a mapping joint name -> number."""
    word = "nonnegative" if allow_zero else "positive"

    def ok(v: Any) -> bool:
        return _is_number(v) and (v >= 0 if allow_zero else v > 0)

    def validate(value: Any) -> float | list[float] | dict[str, float]:
        if isinstance(value, list):
            if (n is None and not value) or (n is not None and len(value) != n):
                count = f"{n} {word} numbers" if n else f"a non-empty list of {word} numbers"
                raise fail(f"expected {count}, got {show(value)}")
            if not all(map(ok, value)):
                count = f"{n} {word} numbers" if n else f"a list of {word} numbers"
                raise fail(f"expected {count}, got {show(value)}")
            return [float(v) for v in value]
        if isinstance(value, dict) and n is None:
            for joint, v in value.items():
                if not isinstance(joint, str) or not ok(v):
                    raise fail(f"joint {show(joint)}: expected a {word} number, got {show(v)}")
            return {joint: float(v) for joint, v in value.items()}
        if _is_number(value):
            if not ok(value):
                raise fail(f"expected a {word} number, got {show(value)}")
            return float(value)
        shapes = f"a list of {n} {word} numbers" if n else "a list or a mapping joint -> number"
        raise fail(f"expected a {word} number or {shapes}, got {show(value)}")

    return validate


def _gain_schema(n: int | None, allow_zero: bool = False) -> WithJsonSchema:
    """The JSON schema of a gain: the shapes it accepts."""
    number = {"type": "number", "minimum" if allow_zero else "exclusiveMinimum": 0}
    array: dict[str, Any] = {"type": "array", "items": number, "minItems": n or 1}
    shapes: list[dict[str, Any]] = [number, {**array, "maxItems": n} if n else array]
    if n is None:
        shapes.append({"type": "object", "additionalProperties": number})
    return WithJsonSchema({"anyOf": shapes})


Gain3 = Annotated[float | list[float], BeforeValidator(_gain_validator(3, False)), _gain_schema(3)]
# Zero is meaningful for an integral gain: no integral action.
Gain3OrZero = Annotated[
    float | list[float], BeforeValidator(_gain_validator(3, True)), _gain_schema(3, True)
]
Gain6 = Annotated[float | list[float], BeforeValidator(_gain_validator(6, False)), _gain_schema(6)]
GainN = Annotated[
    float | list[float] | dict[str, float],
    BeforeValidator(_gain_validator(None, False)),
    _gain_schema(None),
]


def gain_field(description: str) -> Any:
    """An optional gain field: None means the robot's default (``models/<robot>.yaml``)."""
    return Field(default=None, description=f"{description} null = robot default.")


def check_length(name: str, value: Any, n: int, joint_names: Sequence[str] | None = None) -> None:
    """Check a per-joint gain (``GainN``) against the robot: a list must have ``n`` entries, a
    mapping's keys must be joints (when ``joint_names`` is given). Raises InvalidScenarioError."""
    issue: str | UnknownNameError | None = None
    if isinstance(value, list) and len(value) != n:
        issue = f"expected {n} numbers, one per controlled joint, got {len(value)}: {show(value)}"
    elif isinstance(value, dict) and joint_names is not None:
        unknown = [joint for joint in value if joint not in joint_names]
        if unknown:
            issue = UnknownNameError("joint", unknown[0], joint_names)
    if issue is not None:
        raise InvalidScenarioError([ScenarioIssue(None, None, name, str(issue))])


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Stance(_Model):
    """Which feet carry the robot and how they touch the ground."""

    feet: Literal["both", "left", "right"] = Field(default="both", description="Feet in contact.")
    stance_contact: Literal["welded", "ground"] = Field(
        default="ground",
        description="'ground': unilateral frictional contact; 'welded': the stance foot is fixed "
        "to the world (one foot only).",
    )
    swing_clearance: Number = Field(
        default=0.05, ge=0, description="Swing foot height above ground [m]."
    )

    @model_validator(mode="after")
    def _welded_needs_one_foot(self) -> Stance:
        if self.stance_contact == "welded" and self.feet == "both":
            raise fail(
                "'welded' needs one stance foot (feet: left or right), got feet: both",
                key="stance_contact",
            )
        return self


class FootRoll(_Model):
    """Start with the foot rolled onto one of its edges."""

    feet: Literal["left", "right", "both"] = Field(description="Feet rolled.")
    edge: Literal["toe", "heel", "inner", "outer"] = Field(description="Edge kept on the ground.")
    angle_deg: Number = Field(gt=0, le=30, description="Roll angle [deg], in (0, 30].")
    rate_deg_s: Number = Field(
        default=0.0,
        ge=0,
        description=(
            "Initial roll rate [deg/s], the whole robot turning rigidly about the edge further into "
            "the roll (a roll under way, Kanamiya 2018 Sec. 7); 0 = at rest."
        ),
    )


class InitialState(_Model):
    """The state at t = 0, relative to the robot's home posture."""

    posture: dict[str, Number] = Field(
        default_factory=dict, description="Joint name -> angle [deg], overriding home posture."
    )
    base_offset: Vec3 = Field(
        default_factory=lambda: [0.0, 0.0, 0.0], description="Base position offset [m], world."
    )
    foot_roll: FootRoll | None = Field(
        default=None, description="Initial foot roll; null = feet flat."
    )
    recentre_com: Boolean = Field(
        default=False, description="Move the base so the CoM is over the feet."
    )
    perturbation: Number = Field(
        default=0.0,
        ge=0,
        description=(
            "Standard deviation [rad] of a Gaussian perturbation of every initial joint angle, "
            "drawn from the scenario's seed (numpy default_rng(seed)); 0 = none. An ensemble "
            "(balancectl compare --ensemble N) runs seeds 0..N-1."
        ),
    )


Axis = Literal["x", "y", "z"]


class ConstantReference(_Model):
    """Hold the initial value."""

    type: Literal["constant"] = Field(default="constant", description="Hold the initial value.")


def _ramp_field() -> Any:
    """The ``ramp`` option of the sinusoidal references (see controllers/references.py)."""
    return Field(
        default=0.0,
        ge=0,
        description="Amplitude ramp-in time [s]: the amplitude grows by a quintic smoothstep, so the "
        "reference starts at rest (0 = none: the sinusoid starts at full speed).",
    )


class ComSinusoid(_Model):
    """CoM reference: initial position + amplitude * sin(2 pi frequency t + phase) on one axis."""

    type: Literal["sinusoid"] = Field(description="Sinusoid about the initial value.")
    axis: Axis = Field(description="World axis.")
    amplitude: Number = Field(description="Amplitude [m].")
    frequency: Number = Field(gt=0, description="Frequency [Hz].")
    phase: Number = Field(default=0.0, description="Phase [rad].")
    ramp: Number = _ramp_field()
    ramp_shape: Literal["smoothstep", "exponential"] = Field(
        default="smoothstep",
        description="'smoothstep': quintic over [0, ramp]; 'exponential': 1 - exp(-t/ramp), the "
        "authors' MATLAB ramp (ramp = their time constant, 0.25 s).",
    )


class OrientationSinusoid(_Model):
    """Base orientation reference: a sinusoidal rotation about one world axis."""

    type: Literal["sinusoid"] = Field(description="Sinusoid about the initial orientation.")
    axis: Axis = Field(description="World axis of rotation.")
    amplitude_deg: Number = Field(description="Amplitude [deg].")
    frequency: Number = Field(gt=0, description="Frequency [Hz].")
    ramp: Number = _ramp_field()


class SwingSinusoid(_Model):
    """Swing foot reference: a sinusoid about its initial position on one axis."""

    type: Literal["sinusoid"] = Field(description="Sinusoid about the initial position.")
    axis: Axis = Field(description="World axis.")
    amplitude: Number = Field(description="Amplitude [m].")
    frequency: Number = Field(gt=0, description="Frequency [Hz].")


class SwingLift(_Model):
    """Swing foot reference: rise by ``height`` over ``duration`` and stay there."""

    type: Literal["lift"] = Field(description="Lift the swing foot.")
    height: Number = Field(gt=0, description="Lift height [m].")
    duration: Number = Field(gt=0, description="Lift duration [s].")


ComReference = Annotated[ConstantReference | ComSinusoid, Field(discriminator="type")]
OrientationReference = Annotated[
    ConstantReference | OrientationSinusoid,
    Field(discriminator="type"),
]
SwingReference = Annotated[
    ConstantReference | SwingSinusoid | SwingLift,
    Field(discriminator="type"),
]


class ReferencesSettings(_Model):
    """Desired trajectories."""

    com: ComReference = Field(default_factory=ConstantReference, description="CoM reference.")
    base_orientation: OrientationReference = Field(
        default_factory=ConstantReference, description="Base orientation reference."
    )
    swing_foot: SwingReference | None = Field(
        default=None, description="Swing foot reference (one-foot stance); null = none."
    )


class PosturePDGainSettings(_Model):
    """Joint-space PD gains (scalar, one per joint, or joint name -> gain)."""

    kp: GainN | None = gain_field("Proportional gain [N m/rad].")
    kd: GainN | None = gain_field("Derivative gain [N m s/rad].")


class PosturePDSettings(_Model):
    """Joint PD towards the home posture plus gravity compensation."""

    type: Literal["posture_pd"] = Field(description="Posture PD controller.")
    gains: PosturePDGainSettings = Field(
        default_factory=PosturePDGainSettings, description="PD gains."
    )


class MomentumGainSettings(_Model):
    """Gains of the momentum-based controller (Nava et al. 2016)."""

    kp_com: Gain3 | None = gain_field("CoM position gain [1/s^2].")
    kd_com: Gain3 | None = gain_field("CoM velocity gain [1/s].")
    ki_com: Gain3 | None = gain_field("CoM integral gain [1/s^3].")
    kp_ang: Gain3 | None = gain_field("Angular momentum gain [1/s].")
    ki_ang: Gain3OrZero | None = gain_field(
        "Angular momentum integral gain [1/s^2]; 0 = the classical variant of eq. (12)."
    )
    kp_postural: GainN | None = gain_field("Postural task stiffness [N m/rad].")
    kd_postural: GainN | None = gain_field("Postural task damping [N m s/rad].")
    kbar_p: GainN | None = gain_field("Corrected postural stiffness [N m/rad].")
    kbar_d: GainN | None = gain_field("Corrected postural damping [N m s/rad].")


class FrictionSettings(_Model):
    """Contact constraints of the controller's QP (not the simulator's friction)."""

    mu: Number = Field(default=1 / 3, gt=0, description="Static friction coefficient [-].")
    torsional_mu: Number = Field(
        default=1 / 75, gt=0, description="Torsional friction coefficient [m]."
    )
    f_min: Number = Field(default=10.0, ge=0, description="Minimum normal force per foot [N].")


class PosturalRegularization(_Model):
    """The authors' regularisation of the postural task (controller.postural: authors_*); null =
    the form's default (balancectl/controllers/momentum.py POSTURAL_DEFAULTS)."""

    pinv_damping: Number | None = Field(
        default=None,
        ge=0,
        description="eps of the damped Lambda^+ = Lambda^T (Lambda Lambda^T + eps 1)^-1 [-] "
        "(authors_matlab 5e-6, authors_simulink 0.01).",
    )
    pinv_tolerance: Number | None = Field(
        default=None,
        ge=0,
        description="Absolute singular-value tolerance of pinv(N_Lambda M_bar_j, tol) "
        "(authors_matlab 1e-8, authors_simulink 1e-5).",
    )
    identity_stiffness: Number | None = Field(
        default=None, description="c_p of (diag(K) pinv(N M) + c_p 1) N M [1/s^2] (0.1)."
    )
    identity_damping: Number | None = Field(
        default=None,
        description="c_d of (diag(D) pinv(N M) + c_d 1) N M [1/s] (authors_matlab 0.1, "
        "authors_simulink 0).",
    )


class MomentumSettings(_Model):
    """Momentum-based balance control: a QP on the contact wrenches, then joint torques."""

    type: Literal["momentum"] = Field(description="Momentum-based controller.")
    variant: Literal["classical", "corrected"] = Field(
        default="classical",
        description="Postural task: 'classical' or 'corrected' (Nava et al. 2016).",
    )
    qp_solver: Literal["daqp", "quadprog", "clarabel", "osqp", "proxqp"] = Field(
        default="daqp", description="QP solver (qpsolvers name); the runner checks it is installed."
    )
    gains: MomentumGainSettings = Field(default_factory=MomentumGainSettings, description="Gains.")
    friction: FrictionSettings = Field(
        default_factory=FrictionSettings, description="QP contact constraints."
    )
    regularization: Number = Field(default=1e-6, ge=0, description="QP wrench regularization [-].")
    kernel: Literal["c", "python"] | None = Field(
        default=None,
        description=(
            "The per-tick linear algebra: 'c' (the compiled kernel, the default when built) or "
            "'python' (numpy, the reference it is tested against; same results to ~1e-12)."
        ),
    )
    postural: Literal["paper", "authors_matlab", "authors_simulink", "diagonal"] | None = Field(
        default=None,
        description=(
            "The corrected variant's postural term (classical is always eq. 15c): 'paper' (the "
            "default) = eq. (23) as printed; 'authors_matlab' = the custom MATLAB simulator's "
            "form (mex-wholebodymodel, damped N_Lambda at q_j(0)); 'authors_simulink' = the "
            "Simulink torqueBalancing form (damped Lambda^+ everywhere; Python path only); "
            "'diagonal' = eq. (15c)'s gains with eq. (22)'s integral."
        ),
    )
    postural_regularization: PosturalRegularization = Field(
        default_factory=PosturalRegularization,
        description="eps, tol and identity terms of the authors_* postural forms.",
    )
    posture_reference: Literal["fixed", "follow_com"] = Field(
        default="fixed",
        description=(
            "q_j^d: 'fixed' = q_j(0), as in the paper; 'follow_com' = q_j(0) + Q (x_com^d(t) - "
            "x_com^d(0)), the least-inertia posture change that moves the CoM with its reference "
            "at zero angular momentum with the feet fixed (not in the paper)."
        ),
    )


class RamvGainSettings(_Model):
    """Gains of the RAMV controller."""

    k_pc: Gain3 | None = gain_field("CoM position gain [1/s].")
    k_ob: Gain3 | None = gain_field("Base orientation gain [1/s].")
    k_rav: Gain3 | None = gain_field("Reaction angular velocity gain [1/s].")
    k_of: Gain3 | None = gain_field("Foot orientation gain [1/s].")
    k_sw: Gain6 | None = gain_field("Swing foot gain [1/s] (linear, angular).")
    k_limits: Positive | None = Field(
        default=None, description="Joint limit avoidance gain [1/s]. null = robot default."
    )


class ServoSettings(_Model):
    """The joint actuator that tracks the RAM/V joint reference (balancectl/sim/actuator.py).

    ``pd`` (default): a torque-level PD servo computed in the loop, tau = sat(K (q_ref - q) +
    D (dq_ref - dq) [+ g_j(q)]), through the plant's torque input; iCub's default K and D are the
    position-control gains of its simulation model (robotology/icub-models
    iCub/conf/gazebo_icub_{left,right}_leg.ini, gazebo_icub_torso.ini,
    gazebo_icub_left_arm_no_hand.ini, [POSITION_CONTROL]: legs 1000 N m/rad, torso and arms
    100 N m/rad, 10 N m s/rad). ``rigid_engine``: the engine's own position servo (PyBullet
    POSITION_CONTROL, a velocity constraint: rigid up to the torque limit, whatever kp)."""

    type: Literal["pd", "rigid_engine"] = Field(
        default="pd",
        description="'pd': torque-level PD servo in the loop; 'rigid_engine': PyBullet POSITION_CONTROL.",
    )
    stiffness: GainN | None = gain_field("PD stiffness K [N m/rad] (type pd).")
    damping: GainN | None = gain_field("PD damping D [N m s/rad] (type pd).")
    gravity_feedforward: Boolean = Field(
        default=False,
        description="Add the model's joint gravity torques g_j(q) to the PD (type pd).",
    )
    kp: Number = Field(
        default=0.5,
        gt=0,
        description="PyBullet positionGain [-] (type rigid_engine; it does not set a stiffness).",
    )
    kd: Number = Field(
        default=1.0, ge=0, description="PyBullet velocityGain [-] (type rigid_engine)."
    )


class AntiWindupSettings(_Model):
    """Bounds on the integrated joint reference q_ref(k+1) = q_ref(k) + theta_dot dt."""

    enabled: Boolean = Field(default=True, description="Clamp q_ref (false: the raw integral).")
    limit_margin_deg: Number = Field(
        default=1.0, ge=0, description="q_ref stays this far inside the URDF joint range [deg]."
    )
    max_tracking_error_deg: Number = Field(
        default=10.0, gt=0, description="|q_ref - q| is kept at most this per joint [deg]."
    )


class RamvSettings(_Model):
    """Relative angular momentum/velocity (RAMV) balance control by joint velocities."""

    type: Literal["ramv"] = Field(description="RAMV controller.")
    rav: Literal[
        "zero_angular_momentum",
        "reaction_null_space",
        "roll_noncollocated",
        "roll_collocated",
        "roll_collocated_switched",
        "off",
    ] = Field(default="reaction_null_space", description="Reaction angular velocity (RAV) mode.")
    gains: RamvGainSettings = Field(default_factory=RamvGainSettings, description="Gains.")
    damping: Number = Field(
        default=1e-4, gt=0, description="Damping of the pseudo-inverses [-] (keeps them bounded)."
    )
    rav_joints: Literal["torso_and_arms", "arms"] = Field(
        default="torso_and_arms",
        description=(
            "Joints left to the RAV level theta_dot^am of eq. (15): 'torso_and_arms' (J_bar_omega as "
            "written, on iCub the torso too) or 'arms' (the torso held with the base, Sec. 5's "
            "'coupling only via motion in the arms')."
        ),
    )
    foot_yaw: Boolean = Field(
        default=False,
        description=(
            "Eq. (22) with the yaw of the stance sole(s) too (e_oF_z = its yaw at the start minus "
            "now); false: e_oF is the sole tilt only (the paper is silent on yaw)."
        ),
    )
    servo: ServoSettings = Field(default_factory=ServoSettings, description="Joint servo.")
    anti_windup: AntiWindupSettings = Field(
        default_factory=AntiWindupSettings, description="Bounds on the integrated joint reference."
    )


ControllerSettings = Annotated[
    PosturePDSettings | MomentumSettings | RamvSettings,
    Field(discriminator="type"),
]


class Push(_Model):
    """An external force applied to a link for a while."""

    link: str = Field(min_length=1, description="Link pushed (URDF name).")
    t_start: Number = Field(ge=0, description="Start time [s].")
    duration: Number = Field(gt=0, description="Duration [s].")
    force: Vec3 = Field(description="Force [N], world frame.")
    point: Vec3 = Field(
        default_factory=lambda: [0.0, 0.0, 0.0], description="Application point [m], link frame."
    )


class Contact(_Model):
    """Ground contact parameters of the simulator."""

    mu: Number = Field(default=1.0, gt=0, description="Lateral friction coefficient [-].")
    restitution: Number = Field(default=0.0, ge=0, le=1, description="Restitution [-], in [0, 1].")
    rolling_friction: Number = Field(default=0.0, ge=0, description="Rolling friction [-].")
    spinning_friction: Number = Field(default=0.0, ge=0, description="Spinning friction [-].")
    contact_stiffness: Positive | None = Field(
        default=None, description="Contact stiffness [N/m]; null = rigid (engine default)."
    )
    contact_damping: Positive | None = Field(
        default=None, description="Contact damping [N s/m]; null = engine default."
    )


# The engines of balancectl/sim/plant.py's registry (tests/test_plant.py pins the two lists equal).
PlantEngine = Literal["pybullet", "mujoco", "mock"]


class Plant(_Model):
    """The simulated robot: which physics engine, and what it enforces that the model does not."""

    engine: PlantEngine = Field(
        default="pybullet",
        description=(
            "Physics engine: 'pybullet', 'mujoco' (the same URDF in MuJoCo, sim/mujoco_plant.py), "
            "or 'mock' (Pinocchio's forward dynamics with every foot "
            "on the ground welded: no ground contact, no joint limits; for controller tests)."
        ),
    )
    joint_limits: Boolean = Field(
        default=True,
        description=(
            "The engine enforces the URDF joint limits (false: off, to measure what the limits do; "
            "no controller here knows them either way)."
        ),
    )


class Stop(_Model):
    """When a run ends early (a fall or a divergence)."""

    min_base_height: Number = Field(default=0.3, description="Stop below this base height [m].")
    non_foot_contact: Boolean = Field(
        default=True, description="Stop when a non-foot link touches."
    )
    max_joint_error: Number = Field(
        default=1.5, gt=0, description="Stop when the norm of q_j - q_j^d exceeds this [rad]."
    )
    nonfinite: Boolean = Field(
        default=True, description="Stop on a NaN or infinite state or torque."
    )


class Log(_Model):
    """What is written to the HDF5 log."""

    rate: Number = Field(
        default=1000.0, gt=0, description="Log rate [Hz]; must divide the sim rate."
    )
    path: str | None = Field(
        default=None, description="Log file; null = results/<name>/<stamp>/run.h5."
    )


def _whole_ratio(ratio: float) -> int | None:
    """``ratio`` as a whole number >= 1, or None if it is not one (within RATE_RATIO_TOL)."""
    n = round(ratio)
    return n if n >= 1 and abs(ratio - n) <= RATE_RATIO_TOL else None


class Scenario(_Model):
    """One balance experiment: robot, initial state, references, controller, disturbances."""

    name: str = Field(min_length=1, description="Scenario name (used in results/<name>/).")
    description: str = Field(default="", description="Free text.")
    robot: str = Field(
        default="icub", validate_default=True, description="Robot: the stem of a file in models/."
    )
    duration: Number = Field(gt=0, description="Simulated time [s].")
    dt_sim: Number = Field(default=0.001, gt=0, description="Physics time step [s].")
    control_rate: Number = Field(
        default=1000.0,
        gt=0,
        description="Control rate [Hz]; 1/(control_rate dt_sim) must be whole.",
    )
    seed: Integer = Field(default=0, description="Random seed.")
    stance: Stance = Field(default_factory=Stance, description="Feet in contact.")
    initial_state: InitialState = Field(default_factory=InitialState, description="State at t=0.")
    references: ReferencesSettings = Field(
        default_factory=ReferencesSettings, description="References."
    )
    controller: ControllerSettings = Field(description="Controller, chosen by 'type'.")
    pushes: list[Push] = Field(default_factory=list, description="External pushes.")
    contact: Contact = Field(default_factory=Contact, description="Simulated ground contact.")
    plant: Plant = Field(default_factory=Plant, description="The simulated robot.")
    stop: Stop = Field(default_factory=Stop, description="Early-stop conditions.")
    log: Log = Field(default_factory=Log, description="Logging.")

    @field_validator("robot")
    @classmethod
    def _robot_exists(cls, robot: str) -> str:
        valid = available_robots()
        if robot not in valid:
            error = UnknownNameError("robot", robot, valid)
            raise fail(f"{error} (the *.yaml files in {models_dir()})")
        return robot

    @field_validator("dt_sim")
    @classmethod
    def _duration_holds_a_step(cls, dt_sim: float, info: ValidationInfo) -> float:
        duration = info.data.get("duration")
        if duration is not None and duration < dt_sim:
            raise fail(
                f"duration {duration:g} s is shorter than one physics step (dt_sim = {dt_sim:g}"
                " s); a run needs at least one step",
                key="/duration",
            )
        return dt_sim

    @field_validator("control_rate")
    @classmethod
    def _control_rate_divides(cls, rate: float, info: ValidationInfo) -> float:
        dt_sim = info.data.get("dt_sim")
        if dt_sim is not None and _whole_ratio(1 / (rate * dt_sim)) is None:
            raise fail(
                f"{rate:g} Hz with dt_sim = {dt_sim:g} s gives 1/(control_rate dt_sim) = "
                f"{1 / (rate * dt_sim):.6g} physics steps per control tick; it must be a whole "
                "number >= 1"
            )
        return rate

    @field_validator("log")
    @classmethod
    def _log_rate_divides(cls, log: Log, info: ValidationInfo) -> Log:
        dt_sim = info.data.get("dt_sim")
        if dt_sim is not None and _whole_ratio(1 / (log.rate * dt_sim)) is None:
            raise fail(
                f"the log rate {log.rate:g} Hz must divide the sim rate {1 / dt_sim:g} Hz",
                key="rate",
            )
        return log

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control tick: 1/(control_rate dt_sim), a whole number. [-]"""
        return round(1 / (self.control_rate * self.dt_sim))

    @property
    def steps_per_log(self) -> int:
        """Physics steps per logged sample. [-]"""
        return round(1 / (self.log.rate * self.dt_sim))

    @property
    def dt_control(self) -> float:
        """Control period [s]: steps_per_control * dt_sim."""
        return self.steps_per_control * self.dt_sim


def json_schema() -> dict[str, Any]:
    """The JSON schema of a scenario file (for editors and ``balancectl schema``)."""
    return Scenario.model_json_schema()
