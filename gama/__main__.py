"""``python -m gama``: the same as the ``gama`` command (and ``python -m gama.cli``)."""

import sys

from gama.cli import main

sys.exit(main())
