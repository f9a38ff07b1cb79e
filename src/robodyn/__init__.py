"""robodyn: identify a manipulator's Lagrange-Euler model from joint data.

Units: SI and radians everywhere inside the package.
"""

__version__ = "0.1.0"
