"""The grid-world pipeline of the seed paper (see README.md): ``python -m examples.gridworld``."""
