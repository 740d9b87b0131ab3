"""Optimal cooperative control (report Sec. 5): the network optimal-control problem of (22),
value bases (34), the CasADi residuals (HJB, policy evaluation, integral Bellman), policy
iteration (model-based (29) and Algorithm 1), cooperative Q-learning (41), LQ oracles (Riccati,
coupled-Riccati Nash) and direct-collocation best responses.

The problem and what every solver shares are at the top (:mod:`~optcoord.optimal.ocp`, the one
interface of networks and games; :mod:`~optcoord.optimal.network_ocp`, the bases, the
residuals, the weights and quadratures); the solvers by topic below: ``model_based/`` (policy
iteration from the model), ``from_data/`` (learning from records, Q-learning), ``games/``
(shared-state games, LQ games) and ``oracles/`` (collocation, Riccati references).

May import :mod:`optcoord.model` and :mod:`optcoord.errors`; never :mod:`optcoord.consensus`,
the layers above, or :mod:`verify`.
"""

from optcoord._exports import lazy_exports

_MODULES = {
    "bases": ("BASES", "Basis", "make_basis"),
    "from_data.qlearning": (
        "QBasis",
        "QResult",
        "Q_BASES",
        "make_q_basis",
        "q_bellman_function",
        "q_policy_iteration",
        "td_q_learning",
    ),
    "games.game_ocp": ("GameOCP",),
    "model_based.admissibility": ("admissibility", "default_policies"),
    "model_based.pi_settings": ("PISettings",),
    "model_based.policy_iteration": (
        "IterationRecord",
        "METHODS",
        "PIResult",
        "PI_STATUSES",
        "policy_iteration",
    ),
    "network_ocp": ("NetworkOCP",),
    "ocp": ("OptimalControlProblem",),
    "oracles.collocation": (
        "BestResponseResult",
        "CollocationBestResponse",
        "CollocationSettings",
        "SCHEMES",
    ),
    "oracles.lq_oracles": (
        "JointCost",
        "LQNetwork",
        "LQ_STATUSES",
        "NashResult",
        "RiccatiResult",
        "best_response",
        "joint_policy_cost",
        "kleinman",
        "linear_network",
        "nash_equilibrium",
    ),
    "residuals": ("Residuals",),
}

__getattr__, __dir__, __all__ = lazy_exports("optcoord.optimal", _MODULES)
