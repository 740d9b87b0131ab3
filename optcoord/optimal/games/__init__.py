"""Players on one shared state: the game as an optimal-control problem (the coupled HJ
equations) and the linear-quadratic games' coupled Riccati equations (Nash equilibria, best
responses, joint policy costs)."""
