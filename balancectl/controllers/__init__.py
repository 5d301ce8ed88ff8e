"""Controllers; importing this package registers every controller type."""

from balancectl.controllers import momentum, posture_pd, ramv  # noqa: F401
