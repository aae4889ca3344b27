"""``python -m examples.safety_gym single [--quick] ...`` from the repository root (in .venv-sg)."""
import sys

from examples.safety_gym.cli import main

if __name__ == "__main__":
    sys.exit(main())
