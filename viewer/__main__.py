"""``python -m swarmsim.viewer ARGS``: the live viewer, as ``swarmsim serve ARGS``."""

import sys

from swarmsim.cli import main

if __name__ == "__main__":
    sys.exit(main(["serve", *sys.argv[1:]]))
