"""Learning from data: off-policy learning and on-policy evaluation from a record of the
agents (integral Bellman residuals, report (37)-(39)), batch Q-policy iteration from a record
and cooperative Q-learning (41) on simulated transitions."""
