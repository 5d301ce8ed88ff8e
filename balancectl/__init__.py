"""balancectl: a command-line experiment runner for humanoid balance control.

PyBullet is the plant, Pinocchio the controller's model, HDF5 the log. See README.md.
"""

__version__ = "0.1.0"
