"""`python -m sitl`: the same command as `mavquad sitl`."""

import sys

from ground.cli import main

if __name__ == "__main__":
    sys.exit(main(["sitl", *sys.argv[1:]]))
