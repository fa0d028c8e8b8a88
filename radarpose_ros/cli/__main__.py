"""``python -m radarpose_ros.cli``: the ``radarpose`` command."""
import sys

from radarpose_ros.cli import main

sys.exit(main())
