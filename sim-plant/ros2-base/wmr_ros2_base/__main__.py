"""`python -m wmr_ros2_base`: see `cli.py`."""

import sys

from .cli import main

sys.exit(main())
