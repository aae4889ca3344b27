"""``python -m examples.gridworld [--quick | --full]`` from the repository root."""
import sys

from examples.gridworld.cli import main

if __name__ == "__main__":
    sys.exit(main())
