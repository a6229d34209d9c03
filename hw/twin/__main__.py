"""Entry point of ``python -m hw.twin``."""

import sys

from hw.twin.cli import main

sys.exit(main())
