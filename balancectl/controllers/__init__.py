"""Controllers, one module each; importing this package registers every controller type."""

from balancectl.controllers import momentum, posture_pd, ramv  # noqa: F401  (each registers)
from balancectl.controllers.base import REGISTRY, Controller
from balancectl.errors import UnknownNameError


def controller_class(type_name: str) -> type[Controller]:
    """The controller class of scenario ``controller.type`` ``type_name``."""
    try:
        return REGISTRY[type_name]
    except KeyError:
        raise UnknownNameError("controller type", type_name, REGISTRY) from None
