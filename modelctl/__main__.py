"""``python -m modelctl`` is the ``modelctl`` command."""

import sys

from modelctl.cli import main

sys.exit(main())
