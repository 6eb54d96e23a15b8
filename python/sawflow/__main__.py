"""``python -m sawflow``: the command-line interface (sawflow.cli)."""

import sys

from sawflow.cli import main

sys.exit(main())
