"""The references an iterate is compared with: direct-collocation best responses (IPOPT), the
LQ oracles of a network (Riccati, Kleinman, the coupled-Riccati Nash equilibrium) and the
reference rows the optimality checker reads."""
