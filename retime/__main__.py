"""``python -m retime``: the same as the ``retime`` command."""

import sys

from .cli import main

sys.exit(main())
