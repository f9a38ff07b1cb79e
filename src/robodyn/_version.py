"""robodyn's version (one place: the package, the CLI, model and data files read it here)."""

__version__ = "0.2.0"
