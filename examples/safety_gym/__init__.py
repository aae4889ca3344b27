"""Safety-Gymnasium Racecar reach-avoid (issue #14); needs .venv-sg (./run sg-setup)."""
