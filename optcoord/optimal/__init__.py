"""Optimal cooperative control (report Sec. 5): the network optimal-control problem of (22),
value bases (34), the CasADi residuals (HJB, policy evaluation, integral Bellman), policy
iteration (model-based (29) and Algorithm 1), cooperative Q-learning (41), LQ oracles (Riccati,
coupled-Riccati Nash) and direct-collocation best responses.

May import :mod:`optcoord.model` and :mod:`optcoord.errors`; never :mod:`optcoord.consensus`,
the layers above, or :mod:`verify`.
"""

from optcoord._exports import lazy_exports

_TABLE = {
    "admissibility": "admissibility",
    "default_policies": "admissibility",
    "BASES": "bases",
    "Basis": "bases",
    "BestResponseResult": "collocation",
    "CollocationBestResponse": "collocation",
    "CollocationSettings": "collocation",
    "IterationRecord": "policy_iteration",
    "JointCost": "lq_oracles",
    "LQNetwork": "lq_oracles",
    "LQ_STATUSES": "lq_oracles",
    "METHODS": "policy_iteration",
    "NashResult": "lq_oracles",
    "NetworkOCP": "network_ocp",
    "PIResult": "policy_iteration",
    "PISettings": "pi_settings",
    "PI_STATUSES": "policy_iteration",
    "QBasis": "qlearning",
    "QResult": "qlearning",
    "Q_BASES": "qlearning",
    "Residuals": "residuals",
    "RiccatiResult": "lq_oracles",
    "SCHEMES": "collocation",
    "best_response": "lq_oracles",
    "joint_policy_cost": "lq_oracles",
    "kleinman": "lq_oracles",
    "linear_network": "lq_oracles",
    "make_basis": "bases",
    "make_q_basis": "qlearning",
    "nash_equilibrium": "lq_oracles",
    "policy_iteration": "policy_iteration",
    "q_bellman_function": "qlearning",
    "q_policy_iteration": "qlearning",
    "td_q_learning": "qlearning",
}

__all__ = sorted(_TABLE)
__getattr__, __dir__ = lazy_exports("optcoord.optimal", _TABLE)
