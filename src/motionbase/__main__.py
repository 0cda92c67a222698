"""``python -m motionbase``: the ``motionbase`` command line."""

import sys

from motionbase.cli import main

sys.exit(main())
