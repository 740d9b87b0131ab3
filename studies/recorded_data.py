"""How much data learning needs, and how much noise it bears: off-policy learning from records
(Jiang & Jiang, Automatica 2012).

**Two states.** One unstable agent x' = A x + B u (A = [[0, 1], [1, -1]], B = (0, 1)), pinned
to a leader at the origin, Q = I, R = 1, recorded by ``optcoord record``'s own recorder
(probing amplitude 0.5, policy u = -3 p - 2 v) for records of increasing length, then
corrupted by Gaussian measurement noise on the states (standard deviation sigma).  Each record
is learned twice: by the noise-robust estimator (the default: noise estimated from the record,
smoothing, corrections, the interval chosen from the data) and by plain least squares
(``state_noise=0``, Simpson on intervals of 50 samples).  The error is the largest relative
error of the learned value weights against python-control's ``care``.  The figure is the error
against the number of samples, one line per noise level and estimator; a user reads off how
long a record their noise level needs.

**Three states.** The case measured on real-sized records: a 3-state agent with an unstable
eigenvalue 2.18, stabilised by an LQR gain, probed by ten sinusoids in [0.5, 20] rad/s (state
RMS 0.057), recorded by scipy's DOP853 at tolerance 1e-11 every 2 ms (``probed_record``),
in 4, 16 and 4 x 16 s, with noise sigma 0, 1e-3 and 1e-2: both estimators' error and status,
and beside them those of policy iteration on the agent identified by output-error maximum
likelihood (``--algorithm output-error``, for agents known to be linear), which uses whole
episodes (``three_state_table``; ``benchmarks/noisy_records.py`` prints it with the times).

    python -m studies recorded_data --out out/recorded_data [--quick]
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as ca
import control
import numpy as np
from matplotlib.figure import Figure
from scipy.integrate import solve_ivp

from optcoord.io.examples import example_path
from optcoord.io.problem_file import load_problem
from optcoord.jobs.registry import JOBS
from optcoord.model.agents import AgentModel
from optcoord.model.records import Record
from optcoord.optimal.bases import make_basis
from optcoord.optimal.from_data.identified_pi import identified_policy_iteration
from optcoord.optimal.from_data.off_policy import (
    OffPolicyResult,
    OffPolicySettings,
    off_policy_iteration,
)
from optcoord.optimal.network_ocp import NetworkOCP
from studies._common import Claim, save_study

__all__ = ["A3", "B3", "probed_episodes", "probed_record", "run", "three_state_table"]

A = np.array([[0.0, 1.0], [1.0, -1.0]])
B = np.array([[0.0], [1.0]])
EXAMPLE = "unstable_agent.toml"
DT = 0.002

A3 = np.array(
    [
        [2.0409191213851825, -2.5556650313141818, 0.41809884672577885],
        [-0.5677696061279298, -0.45264929211044586, -0.2155971630897659],
        [-2.019986129147251, -0.23193237764418947, -0.8652130762749417],
    ]
)
"""The 3-state agent: eigenvalues 2.18, -1.28, -0.18."""
B3 = np.array([[3.3229995166448827], [0.22578661322792176], [-0.3526307943415954]])
K3 = control.lqr(A3, B3, 10 * np.eye(3), np.eye(1))[0]
"""Its behaviour gain, LQR with Q = 10 I, R = 1."""


def probed_record(
    episodes: int = 4,
    horizon: float = 16.0,
    *,
    dt: float = DT,
    amplitude: float = 0.18,
    seed: int = 0,
) -> Record:
    """Episodes of ``x' = A3 x + B3 u``, ``u = -K3 x + amplitude sum_k sin(w_k t + phi_k)``
    (ten sinusoids, ``w_k`` uniform in [0.5, 20] rad/s, ``x(0) ~ N(0, 0.05^2 I)``), by DOP853 at
    tolerance 1e-11, sampled every ``dt``; seeded."""
    return probed_episodes(
        lambda x, u: A3 @ x + B3[:, 0] * u,
        lambda x: -(K3 @ x)[0],
        lambda rng: rng.normal(scale=0.05, size=3),
        np.random.default_rng(seed),
        episodes=episodes,
        horizon=horizon,
        dt=dt,
        amplitude=amplitude,
    )


def probed_episodes(
    rhs: Callable[[np.ndarray, float], np.ndarray],
    feedback: Callable[[np.ndarray], Any],
    start: Callable[[np.random.Generator], np.ndarray],
    rng: np.random.Generator,
    *,
    episodes: int,
    horizon: float,
    dt: float,
    amplitude: float,
    band: tuple[float, float] = (0.5, 20.0),
    sinusoids: int = 10,
) -> Record:
    """Episodes of one agent ``x' = rhs(x, u)`` under ``u = feedback(x) + amplitude sum_k
    sin(w_k t + phi_k)`` (``w_k`` uniform in ``band``, ``phi_k`` in [0, 2 pi)), from
    ``x(0) = start(rng)``, by DOP853 at tolerance 1e-11, sampled every ``dt``, 1 s apart; each
    episode draws its frequencies, phases and start from ``rng`` in that order."""
    ts, xs, us, labels = [], [], [], []
    for episode in range(episodes):
        freq, phase = rng.uniform(*band, sinusoids), rng.uniform(0, 2 * np.pi, sinusoids)
        x0 = start(rng)

        def inputs(
            t: float, x: np.ndarray, freq: np.ndarray = freq, phase: np.ndarray = phase
        ) -> float:
            return float(feedback(x) + amplitude * np.sin(freq * t + phase).sum())

        t = np.arange(0.0, horizon + dt / 2, dt)
        sol = solve_ivp(
            lambda s, x: rhs(x, inputs(s, x)),
            (0.0, t[-1]),
            x0,
            t_eval=t,
            rtol=1e-11,
            atol=1e-13,
            method="DOP853",
        )
        ts.append(t + episode * (horizon + 1.0))
        xs.append(sol.y.T)
        us.append([inputs(s, x) for s, x in zip(t, sol.y.T, strict=True)])
        labels.append(np.full(t.size, episode))
    x = np.concatenate(xs)[:, None, :]
    u = np.asarray(np.concatenate(us))[:, None, None]
    return Record.from_arrays(np.concatenate(ts), x, u, np.concatenate(labels))


def three_state_truth() -> np.ndarray:
    """The value weights of care(A3, B3, I, 1) in the quadratic basis's order."""
    p = control.care(A3, B3, np.eye(3), np.eye(1))[0]
    rows, cols = np.triu_indices(3)
    return np.asarray(np.where(rows == cols, 1.0, 2.0) * p[rows, cols])


def three_state_table(
    sigmas: list[float], records: list[tuple[int, float]], *, seed: int = 5
) -> list[dict[str, Any]]:
    """Both estimators on :func:`probed_record` of each ``(episodes, horizon)`` with noise of
    each ``sigma``: per cell the error, status, estimate and time of ``new`` and ``plain``, and
    of ``identified`` (output-error identification, then policy iteration)."""
    ocp = NetworkOCP.build(
        [AgentModel.linear(A3, B3)], [[1]], q=1.0, r=1.0, pinning=[1.0], leader=[0.0] * 3
    )
    basis = make_basis("quadratic", 0, [], 3, pinned=1.0)
    truth = three_state_truth()
    rng = np.random.default_rng(seed)
    rows = []
    for episodes, horizon in records:
        clean = probed_record(episodes, horizon)
        for sigma in sigmas:
            noisy = Record.from_arrays(
                clean.t,
                clean.x + sigma * rng.standard_normal(clean.x.shape),
                clean.u,
                clean.episode,
            )
            row: dict[str, Any] = {"seconds": episodes * horizon, "sigma": sigma}
            for name, noise in (("new", None), ("plain", 0.0)):
                settings = OffPolicySettings(max_iterations=40, state_noise=noise)
                row[name] = _cell(
                    truth, off_policy_iteration, noisy, ocp, [basis], [_behaviour], settings
                )
            row["identified"] = _cell(
                truth, identified_policy_iteration, noisy, ocp, [basis], [_behaviour_function()]
            )
            rows.append(row)
    return rows


def _behaviour(x: np.ndarray) -> np.ndarray:
    """The 3-state agent's behaviour policy -K3 x."""
    return np.asarray(-x @ K3.T)


def _behaviour_function() -> ca.Function:
    """-K3 x as a CasADi function (the initial policy of policy iteration on a model)."""
    x = ca.SX.sym("x", 3)
    return ca.Function("behaviour", [x], [-ca.mtimes(ca.DM(K3), x)])


def _cell(truth: np.ndarray, learn: Callable[..., Any], *args: Any) -> dict[str, Any]:
    """``learn(*args)``, timed: its status, error against ``truth``, bound and interval."""
    start = time.perf_counter()
    result = learn(*args)
    seconds = time.perf_counter() - start
    error = float(np.abs(result.theta[0] - truth).max() / np.abs(truth).max())
    return {
        "status": result.status,
        "relative_error": error,
        "error_estimate": result.error_estimate,
        "interval": getattr(result, "interval", None),
        "seconds": seconds,
    }


def _learn(record: Record, ocp: NetworkOCP, noise: float | None) -> OffPolicyResult:
    basis = make_basis("quadratic", 0, [], 2, pinned=1.0)
    per = 50 if noise == 0.0 else None
    settings = OffPolicySettings(max_iterations=40, state_noise=noise, samples_per_interval=per)

    def start(states: np.ndarray) -> np.ndarray:
        return np.asarray(-(3.0 * states[:, [0]] + 2.0 * states[:, [1]]))

    return off_policy_iteration(record, ocp, [basis], [start], settings)


def _figure(rows: list[dict[str, Any]], sigmas: list[float], table: list[dict[str, Any]]) -> Figure:
    """Error against the record's length, one line per noise level and estimator (solid: the
    noise-robust default, dashed: plain least squares); left two states, right three."""
    fig = Figure(figsize=(10.0, 4.0))
    left, right = fig.subplots(1, 2)
    for k, sigma in enumerate(sigmas):
        colour = f"C{k}"
        label = f"sigma = {sigma:g}" if sigma else "noise-free"
        mine = [r for r in rows if r["sigma"] == sigma]
        samples = [r["samples"] for r in mine]
        left.loglog(
            samples, [max(r["relative_error"], 1e-16) for r in mine], "o-", c=colour, label=label
        )
        left.loglog(
            samples, [max(r["plain"]["relative_error"], 1e-16) for r in mine], "x--", c=colour
        )
        cells = [r for r in table if r["sigma"] == sigma]
        if cells:
            seconds = [r["seconds"] for r in cells]
            right.loglog(
                seconds,
                [max(r["new"]["relative_error"], 1e-16) for r in cells],
                "o-",
                c=colour,
                label=label,
            )
            right.loglog(
                seconds, [max(r["plain"]["relative_error"], 1e-16) for r in cells], "x--", c=colour
            )
            right.loglog(
                seconds,
                [max(r["identified"]["relative_error"], 1e-16) for r in cells],
                "s:",
                c=colour,
            )
    left.set_xlabel("samples in the record (dt = 2 ms)")
    left.set_ylabel("relative error of the learned value")
    left.set_title("two states (solid: default, dashed: plain least squares)", fontsize=9)
    right.set_xlabel("seconds of record (dt = 2 ms)")
    right.set_title("three states, RMS 0.057 (dotted: output-error)", fontsize=9)
    for ax in (left, right):
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _two_state_truth() -> np.ndarray:
    p = control.care(A, B, np.eye(2), np.eye(1))[0]
    return np.array([p[0, 0], 2 * p[0, 1], p[1, 1]])


def _two_state_rows(horizons: list[float], sigmas: list[float]) -> list[dict[str, Any]]:
    """The two-state agent recorded by ``optcoord record``, learned by both estimators."""
    problem = load_problem(example_path(EXAMPLE))
    truth = _two_state_truth()
    ocp = NetworkOCP.from_problem(problem)
    rng = np.random.default_rng(0)
    rows = []
    for horizon in horizons:
        recorder = JOBS["record"]
        options = {"horizon": horizon, "dt": DT, "noise": 0.5, "seed": 1}
        clean = recorder.run(recorder.prepare(problem, options)).result
        for sigma in sigmas:
            noisy = Record.from_arrays(
                clean.t, clean.x + sigma * rng.standard_normal(clean.x.shape), clean.u
            )
            new, plain = (_cell(truth, _learn, noisy, ocp, noise) for noise in (None, 0.0))
            rows.append(
                {"horizon": horizon, "samples": int(clean.t.size), "sigma": sigma}
                | new
                | {"plain": plain}
            )
    return rows


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Writes recorded_data.png and summary.json."""
    horizons = [1.0, 4.0] if quick else [1.0, 2.0, 4.0, 8.0, 16.0]
    sigmas = [0.0, 1e-3] if quick else [0.0, 1e-4, 1e-3, 1e-2]
    rows = _two_state_rows(horizons, sigmas)
    records = [(1, 4.0)] if quick else [(1, 4.0), (1, 16.0), (4, 16.0)]
    table = three_state_table([0.0, 1e-3] if quick else [0.0, 1e-3, 1e-2], records)
    fig = _figure(rows, sigmas, table)
    summary: dict[str, Any] = {
        "parameters": {"A": A.tolist(), "B": B.tolist(), "dt": DT, "probing": 0.5},
        "three_state": {"A": A3.tolist(), "B": B3.tolist(), "K0": K3.tolist(), "probing": 0.18},
        "riccati_weights": _two_state_truth().tolist(),
        "three_state_riccati_weights": three_state_truth().tolist(),
        "runs": rows,
        "three_state_runs": table,
    }
    clean_rows = [r for r in rows if r["sigma"] == 0.0]
    worst = max(r["relative_error"] for r in clean_rows)
    cells = [*rows, *(r["plain"] for r in rows)]
    cells += [r[name] for r in table for name in ("new", "plain", "identified")]
    false = [c for c in cells if c["status"] == "converged" and c["relative_error"] > 1e-3]
    claims = [
        Claim(
            "from noise-free data under any exploring input, model-free policy iteration "
            "converges to the optimal (Riccati) value",
            "Jiang & Jiang, Automatica 2012, Theorem 7",
            all(r["status"] == "converged" for r in clean_rows) and worst < 1e-6,
            f"noise-free records of {clean_rows[0]['samples']}-{clean_rows[-1]['samples']} "
            f"samples: all converged, largest relative error {worst:.2g}",
        ),
        Claim(
            "converged means the learned value is within the tolerance (1e-3), noise or not",
            "optcoord's learning contract (docs/policy-iteration.md, noisy records)",
            not false,
            f"{len(cells)} runs of both estimators, {len(false)} converged above 1e-3",
        ),
        _estimate_claim(table),
    ]
    if any(r["seconds"] == 64.0 for r in table):
        claims.append(_target_claim(table))
    save_study(out_dir, {"recorded_data": fig}, summary, claims)
    return summary


def _estimate_claim(table: list[dict[str, Any]]) -> Claim:
    """Output-error's error estimate (three standard deviations) bounds its error."""
    noisy = [r["identified"] for r in table if r["sigma"] > 0]
    worst = max(c["relative_error"] / c["error_estimate"] for c in noisy)
    return Claim(
        "the error estimate of policy iteration on an identified agent bounds its error",
        "optcoord's learning contract (docs/policy-iteration.md, output-error)",
        worst <= 1.0,
        f"{len(noisy)} noisy records: the error is at most {worst:.2f} of the estimate",
    )


def _target_claim(table: list[dict[str, Any]]) -> Claim:
    """On 4 x 16 s, output-error's error is at most sigma (1e-3 at 1e-3, 1e-2 at 1e-2)."""
    long = [r for r in table if r["seconds"] == 64.0 and r["sigma"] > 0]
    found = ", ".join(f"{r['identified']['relative_error']:.2g} at {r['sigma']:g}" for r in long)
    return Claim(
        "from 4 x 16 s of a 3-state unstable agent, the value is learned to 1e-3 at noise 1e-3 "
        "and to 1e-2 at noise 1e-2",
        "the accuracy asked of noise-robust learning (docs/policy-iteration.md)",
        all(r["identified"]["relative_error"] <= r["sigma"] for r in long),
        f"output-error: {found}",
    )
