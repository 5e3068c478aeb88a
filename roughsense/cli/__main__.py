import sys

from roughsense.cli import main

sys.exit(main())
