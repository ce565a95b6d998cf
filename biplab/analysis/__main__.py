"""``python -m biplab.analysis``."""

import sys

from biplab.analysis.cli import main

sys.exit(main())
