"""``python -m cspace_ompl``: the ``cspace-ompl`` command."""

import sys

from .cli import main

sys.exit(main())
