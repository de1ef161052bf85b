"""``python -m ndfield`` runs the command line."""

import sys

from ndfield.cli import main

sys.exit(main())
