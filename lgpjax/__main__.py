"""``python -m lgpjax`` runs the command line."""

import sys

from lgpjax.cli import main

sys.exit(main())
