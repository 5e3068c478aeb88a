"""``python -m roughsense``: the command line (same as the ``roughsense`` script)."""

import sys

from roughsense.cli.entry import main

sys.exit(main())
