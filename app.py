"""garnet_viz's main job: make or find a database and show what it holds. See --help."""

import sys

from garnet_viz.commands.app import main

if __name__ == "__main__":
    sys.exit(main())
