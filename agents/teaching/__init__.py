"""Teachers (a stored agent or the batched iLQR MPC) and their demonstrations (``teacher``),
and the DAgger students they teach (``student_training``)."""
