"""``python -m planner_client``: the command line."""

import sys

from planner_client.cli import main

sys.exit(main())
