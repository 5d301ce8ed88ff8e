"""What a controller declares beside its settings model: the signals it logs under
``/controller`` (names, per-tick shapes, units, element names) and the figures that draw them.

Light on purpose (no numpy, no h5py): the settings modules (balancectl/controllers/*_settings.py)
declare with it, the log layer reads it. The shared machinery asks these declarations and names
no controller's signal itself:

* the log schema (balancectl/log/schema.py ``controller_spec``, ``signal_elements``): units,
  descriptions and element names of ``/controller/<name>``;
* ``balancectl plot`` (balancectl/analysis/plots): one figure per :class:`Plot` the log's
  controller declares whose signals the log has;
* ``balancectl compare`` (balancectl/experiments/compare.py): one overlay figure per
  :class:`Overlay` a run's controller declares and logged, with the runs of that controller.

A log's declarations are its own controller's (:func:`declarations_for`): another controller's
figure is never drawn because it names a signal of the same name.

The table is filled by the controllers registry (balancectl/controllers/__init__.py), for each
entry when the registry is imported and by ``register_controller`` (as qpsolvers fills its solver
table at import). This module imports no controller: whoever needs the declarations imports the
registry first (the scenario schema, hence the CLI and the runner, ``plot`` and ``compare`` do);
a log read with ``balancectl.log`` alone finds the units and descriptions in its datasets'
attributes, and its controller vectors' element names once the registry is imported.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, ClassVar, NamedTuple

from balancectl.fields import SettingsModel

FOOT = "<foot>"  # in a signal name: one signal per contact name (``e_oF_<foot>``)
XYZ = ("x", "y", "z")


def named(names: Iterable[str], units: str) -> tuple[tuple[str, str], ...]:
    """(name, units) for each element name: the elements of a vector signal."""
    return tuple((name, units) for name in names)


LIN_ANG = tuple(f"linear_{a}" for a in XYZ), tuple(f"angular_{a}" for a in XYZ)
TWIST = tuple(f"v_{a}" for a in XYZ), tuple(f"omega_{a}" for a in XYZ)
MOMENTUM_ELEMENTS = named(LIN_ANG[0], "kg m/s") + named(LIN_ANG[1], "kg m^2/s")
TWIST_ELEMENTS = named(TWIST[0], "m/s") + named(TWIST[1], "rad/s")


class Signal(NamedTuple):
    """One signal a controller logs under ``/controller/<name>`` (``Command.signals``)."""

    name: str  # FOOT in it: one signal per contact name, FOOT also replaced in the description
    units: str  # one string for the dataset ("N; N m": linear part; angular part)
    description: str  # with the equation it comes from
    shape: tuple[int | str, ...] | None = None  # per tick ("n": joints); None: not checked
    elements: tuple[tuple[str, str], ...] | None = None  # (name, units) per element, if fixed
    aliases: tuple[str, ...] = ()  # other spellings the figures accept (logs of other tools)

    def for_name(self, name: str) -> Signal | None:
        """This declaration as it applies to the logged ``name`` (a FOOT name filled in), or
        None when it does not name it."""
        if FOOT not in self.name:
            return self if name == self.name else None
        head, _, tail = self.name.partition(FOOT)
        foot = name[len(head) : len(name) - len(tail)] if tail else name[len(head) :]
        if not (name.startswith(head) and name.endswith(tail) and foot):
            return None
        return self._replace(name=name, description=self.description.replace(FOOT, foot))


class Plot(NamedTuple):
    """A figure of one run (``balancectl plot`` writes ``<name>.<format>``): ``draw`` is a
    callable, or its ``"module:function"`` path (imported when plotted), taking the plot layer's
    ``RunData`` and returning a matplotlib Figure, or None when the log lacks what it draws. It
    is drawn for a log that has any of ``signals``."""

    name: str
    draw: str | Callable[[Any], Any]
    signals: tuple[str, ...]


class Overlay(NamedTuple):
    """A ``balancectl compare`` figure ``<name>``: ``signal`` of every run per element (solid),
    with ``reference`` dashed, when some run has ``signal``."""

    name: str
    signal: str
    reference: str | None
    symbol: str  # the y label's symbol ("Δω")
    units: str
    title: str
    reference_label: str = "desired"


class ControllerSettings(SettingsModel):
    """The base of a controller's settings model: its declarations as class variables (not
    settings: they are neither validated nor dumped)."""

    signals: ClassVar[tuple[Signal, ...]] = ()
    plots: ClassVar[tuple[Plot, ...]] = ()
    overlays: ClassVar[tuple[Overlay, ...]] = ()


_DECLARED: dict[str, type[ControllerSettings]] = {}  # controller type -> settings model
_REGISTERED: set[str] = set()  # every registered controller type (declaring or not)


def declare(type_name: str, settings: type[SettingsModel]) -> None:
    """Record the declarations of controller ``type_name`` (its settings model's class
    variables; a model without them declares nothing)."""
    _REGISTERED.add(type_name)
    if isinstance(settings, type) and issubclass(settings, ControllerSettings):
        _DECLARED[type_name] = settings
    else:
        _DECLARED.pop(type_name, None)


def forget(type_name: str) -> None:
    _REGISTERED.discard(type_name)
    _DECLARED.pop(type_name, None)


def declared() -> dict[str, type[ControllerSettings]]:
    """Controller type -> its settings model, for every declaring controller registered so far
    (module docstring)."""
    return dict(_DECLARED)


def declarations_for(controller: str | None) -> list[type[ControllerSettings]]:
    """The declarations that apply to a log of ``controller`` (its ``controller`` attribute):
    that controller's own when it is registered (none when it declares nothing), so a figure or
    overlay is drawn for the log's controller only, never because another controller declares a
    signal of the same name; every declaring controller's for a log of a controller not
    registered here (another tool's log, its signals found by their declared spellings)."""
    if controller in _REGISTERED:
        return [_DECLARED[controller]] if controller in _DECLARED else []
    return list(_DECLARED.values())


def find_signal(name: str, controller: str | None = None) -> Signal | None:
    """The declaration of ``/controller/<name>`` by ``controller`` (the log's ``controller``
    attribute; :func:`declarations_for`)."""
    for settings in declarations_for(controller):
        for signal in settings.signals:
            found = signal.for_name(name)
            if found is not None:
                return found
    return None
