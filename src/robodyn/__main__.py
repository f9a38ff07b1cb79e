"""``python -m robodyn``: the same as the ``robodyn`` command."""

from .cli import run

run()
