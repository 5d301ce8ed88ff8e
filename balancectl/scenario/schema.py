"""The scenario schema: pydantic models of one balance experiment, and the errors they produce.

Every model forbids unknown keys. Validators raise ``PydanticCustomError("scenario", ...)`` with
finished human text (and optionally a sub-``key``), which ``balancectl.scenario.loader`` turns into
``file:line key: message`` issues.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union

from pydantic import (
    BeforeValidator,
    Field,
    ValidationInfo,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from balancectl.controllers import CONTROLLERS, REGISTRY_LISTENERS
from balancectl.controllers.momentum_settings import (  # noqa: F401  (re-exported)
    FrictionSettings,
    MomentumGainSettings,
    MomentumSettings,
    PosturalRegularization,
)
from balancectl.controllers.posture_pd_settings import (  # noqa: F401  (re-exported)
    PosturePDGainSettings,
    PosturePDSettings,
)
from balancectl.controllers.ramv_settings import (  # noqa: F401  (re-exported)
    AntiWindupSettings,
    RamvGainSettings,
    RamvSettings,
    ServoSettings,
)
from balancectl.controllers.references_settings import (  # noqa: F401  (re-exported)
    Axis,
    ComReference,
    ComSinusoid,
    ConstantReference,
    OrientationReference,
    OrientationSinusoid,
    ReferencesSettings,
    SwingLift,
    SwingReference,
    SwingSinusoid,
)
from balancectl.engine_options import engine_option_issues
from balancectl.errors import ScenarioError, UnknownNameError
from balancectl.fields import (  # noqa: F401  (re-exported: the schema's vocabulary)
    Boolean,
    Gain3,
    Gain3OrZero,
    Gain6,
    GainN,
    Integer,
    Number,
    Positive,
    SettingsModel,
    Vec3,
    fail,
    gain_field,
    show,
)
from balancectl.paths import (
    MAX_NAME_CHARS,
    available_robots,
    is_plain_name,
    models_dir,
    plugin_robots,
    robot_unavailable,
)
from balancectl.sim.engines import ENGINE_LISTENERS, ENGINES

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


_Model = SettingsModel  # every scenario model forbids unknown keys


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


# The union of every controller type's settings model, from the one registry
# (balancectl/controllers/__init__.py CONTROLLERS), discriminated by `type`.
if TYPE_CHECKING:
    ControllerSettings = PosturePDSettings | MomentumSettings | RamvSettings
else:
    ControllerSettings = Annotated[
        Union[tuple(entry.settings for entry in CONTROLLERS.values())],  # noqa: UP007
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


# The engines of the registry (balancectl/sim/engines.py: the built-ins and the plug-ins'),
# rebuilt when it changes (tests/test_plant.py pins the two lists equal).
if TYPE_CHECKING:
    PlantEngine = str
else:
    PlantEngine = Literal[tuple(ENGINES)]


def _joint_damping(value: Any) -> Any:
    """plant.joint_damping: 'urdf', a nonnegative number, or a mapping joint -> nonnegative
    number (the joint names are checked against the robot by Scenario)."""
    if value == "urdf":
        return value
    if isinstance(value, dict):
        for joint, v in value.items():
            if not isinstance(joint, str) or not (_nonneg_number(v)):
                raise fail(
                    f"joint {show(joint)}: expected a nonnegative number [N m s/rad], got {show(v)}",
                    key=str(joint),
                )
        return {joint: float(v) for joint, v in value.items()}
    if _nonneg_number(value):
        return float(value)
    raise fail(
        "expected 'urdf' (the URDF's <dynamics damping>), a nonnegative number [N m s/rad] or a "
        f"mapping joint -> nonnegative number, got {show(value)}"
    )


def _nonneg_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0


class Plant(_Model):
    """The simulated robot: which physics engine, and what it enforces that the model does not."""

    engine: PlantEngine = Field(
        default="pybullet",
        description=(
            "Physics engine: 'pybullet', 'mujoco' (the same URDF in MuJoCo, sim/mujoco_plant.py), "
            "or 'mock' (Pinocchio's forward dynamics with every foot "
            "on the ground welded: no ground contact, no joint limits; for controller tests), "
            "or a plug-in's (balancectl.engines entry points)."
        ),
    )
    joint_limits: Boolean = Field(
        default=True,
        description=(
            "The engine enforces the URDF joint limits (false: off, to measure what the limits do; "
            "no controller here knows them either way)."
        ),
    )
    joint_damping: Annotated[
        Literal["urdf"] | float | dict[str, float],
        BeforeValidator(_joint_damping),
        WithJsonSchema(
            {
                "anyOf": [
                    {"const": "urdf"},
                    {"type": "number", "minimum": 0},
                    {"type": "object", "additionalProperties": {"type": "number", "minimum": 0}},
                ]
            }
        ),
    ] = Field(
        default="urdf",
        description=(
            "Viscous joint damping D [N m s/rad], applied by the engine as -D dq_j at every "
            "physics step: 'urdf' (the default) = each joint's <dynamics damping> of the robot's "
            "URDF (iCubGazeboV2_5: 1.0, as the 2016 Gazebo iCub; TALOS: 1.0 torso and arms, 0 "
            "legs); a number = that on every joint (0 = none, the rigid-body model exactly); a "
            "mapping joint -> number overrides the URDF's value of the joints it names."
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
    if not math.isfinite(ratio):
        return None
    n = round(ratio)
    return n if n >= 1 and abs(ratio - n) <= RATE_RATIO_TOL else None


# The physics steps of one run (duration / dt_sim): 1e9 is 11.6 simulated days at 1 kHz; more
# is a mistake (or an overflow: 1e308 / 1e-308 is infinite).
MAX_STEPS = 1e9


class Scenario(_Model):
    """One balance experiment: robot, initial state, references, controller, disturbances."""

    name: str = Field(
        min_length=1,
        description="Scenario name (used in results/<name>/): letters, digits, -, _ and . only,"
        " not . or .. (a folder name that stays inside the results folder).",
    )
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

    @field_validator("name")
    @classmethod
    def _plain_name(cls, name: str) -> str:
        if not is_plain_name(name):
            raise fail(
                f"expected a plain name (letters, digits, -, _ and ., no '..', at most"
                f" {MAX_NAME_CHARS} characters): it names the folder results/<name>/, which"
                f" must stay inside the results folder; got {show(name)}"
            )
        return name

    @field_validator("robot")
    @classmethod
    def _robot_exists(cls, robot: str) -> str:
        valid = available_robots()
        if robot not in valid:
            error = UnknownNameError("robot", robot, valid, why=robot_unavailable(robot))
            plugged = " and the plug-ins' robots" if plugin_robots() else ""
            raise fail(f"{error} (the *.yaml files in {models_dir()}{plugged})")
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
        steps = duration / dt_sim if duration is not None else 0.0
        if not steps <= MAX_STEPS:  # also an overflow to inf (duration: 1e308, dt_sim: 1e-308)
            raise fail(
                f"duration / dt_sim = {duration:g} s / {dt_sim:g} s = {steps:.3g} physics steps;"
                f" a run may have at most {MAX_STEPS:.0e}",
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

    @model_validator(mode="after")
    def _swing_foot_needs_one_stance_foot(self) -> Scenario:
        """A swing-foot reference on two feet would be ignored without a word: refused."""
        if self.references.swing_foot is not None and self.stance.feet == "both":
            raise fail(
                "a swing-foot reference needs a one-foot stance (stance.feet: left or right, the"
                " other foot swings), got stance.feet: both",
                key="/references.swing_foot",
            )
        return self

    @model_validator(mode="after")
    def _engine_accepts_the_options(self) -> Scenario:
        """Options the chosen engine cannot honour (engine_options.py), refused here so that
        ``validate`` finds them with file:line before any engine starts."""
        c = self.contact
        servo = getattr(self.controller, "servo", None)
        refused = engine_option_issues(
            self.plant.engine,
            c.restitution,
            c.contact_stiffness,
            c.contact_damping,
            getattr(servo, "type", None),
        )
        if refused:
            key, message = refused[0]
            raise fail(message, key=f"/{key}")
        return self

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


def _rebuild_controller_union() -> None:
    """The ``controller`` field's union again, from the registry as it is now
    (balancectl.controllers.register_controller calls it)."""
    field = Scenario.model_fields["controller"]
    field.annotation = Union[tuple(entry.settings for entry in CONTROLLERS.values())]  # type: ignore[assignment]  # noqa: UP007
    Scenario.model_rebuild(force=True)


REGISTRY_LISTENERS.append(_rebuild_controller_union)


def _rebuild_plant_engine() -> None:
    """``plant.engine``'s Literal again, from the engines' registry as it is now
    (balancectl.sim.engines.register_engine calls it)."""
    global PlantEngine
    PlantEngine = Literal[tuple(ENGINES)]  # type: ignore[assignment,valid-type]
    Plant.model_fields["engine"].annotation = PlantEngine
    Plant.model_rebuild(force=True)
    Scenario.model_rebuild(force=True)


ENGINE_LISTENERS.append(_rebuild_plant_engine)
