"""``python -m hexplan``: the command line."""

import sys

from hexplan.cli import main

sys.exit(main())
