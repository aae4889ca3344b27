"""MILP/LP backend: a solver-neutral model, solver adapters, encodings, dynamics and repair."""
