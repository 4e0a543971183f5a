"""``python -m swarmsim`` is the ``swarmsim`` command."""

import sys

from swarmsim.cli import main

sys.exit(main())
