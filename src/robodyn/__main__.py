"""``python -m robodyn``: the same as the ``robodyn`` command."""

import sys

from .cli import main

sys.exit(main())
