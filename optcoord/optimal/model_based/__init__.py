"""Policy iteration from the model: the joint policy's admissibility, policy evaluation on the
probe states (report (29)-(30), Algorithm 1's evaluation step) and the iteration itself, with
its settings and statuses."""
