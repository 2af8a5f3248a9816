"""``python -m rc_bullet``: the ``rc-bullet`` command line."""

import sys

from rc_bullet.cli import main

sys.exit(main())
