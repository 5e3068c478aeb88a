import sys

from roughsense.cli.entry import main

sys.exit(main())
