"""``python -m retime.cli``: the same as the ``retime`` command."""

import sys

from . import main

sys.exit(main())
