"""``python -m jvtrack.cli``: the same as the ``jvtrack`` command."""
import sys

from jvtrack.cli import main

sys.exit(main())
