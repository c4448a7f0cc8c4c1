"""``python -m alignability``: the same as the ``alignability`` command."""

import sys

from .cli import main

sys.exit(main())
