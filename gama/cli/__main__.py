"""``python -m gama.cli``, the same as the ``gama`` command."""

import sys

from gama.cli import main

sys.exit(main())
