"""The seed paper's multi-agent experiment (issue #15): two Point robots cover two goals."""
