"""Standard gains (11) against Theorem 1 and 2 gains over random switching networks.

Two campaigns of random "ring plus chords" sequences (the directed ring spread over the period,
so every period's union is complete; chords with probability 0.15 in every matrix), single
integrators with uniform initial states in [-1, 1], dwell times uniform in [0.1, 0.3] s, 60 s
simulated (30 s at quick size):

* without delays: the standard gains (11) against Theorem 1's (objective ``report``);
* with delay bounds uniform in [0, 0.1] s: the standard gains against Theorem 2's.

For each method the share of draws not at consensus at the horizon (final spread above 1e-6
of the initial) and the share with some failed verdict (gain conditions, Lyapunov/contraction,
run consistency), with 95% Wilson intervals.  A finite horizon cannot show asymptotic
consensus, so the claim checked is that no Theorem run stalls: each is at consensus or still
contracting (its spread at the end below its spread at half the horizon).  The report's
claim is the expectation: Theorem 1/2 gains reach consensus on every sequentially complete
sequence (their conditions hold by construction); gains (11) are not covered and may fail
(Example 1 is a case where they do).  Full size runs on a Dask LocalCluster; ``quick`` runs the
same tasks in-process.

    python -m studies campaign_standard_vs_theorem --out out/campaign [--quick]
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from optcoord.campaign.engine import run_campaign
from optcoord.campaign.rows import read_results
from optcoord.campaign.spec import campaign_from_dict
from optcoord.campaign.summary import summarise
from optcoord.campaign.summary_page import rates_figure
from studies._common import Claim, save_study


def _campaign(
    seeds: int, agents: int, delay: list[float], theorem: int, horizon: float = 40.0
) -> dict[str, Any]:
    return {
        "campaign": {"seeds": seeds, "name": f"standard_vs_theorem{theorem}"},
        "generator": {
            "family": "ring_chords",
            "agents": agents,
            "p": 0.15,
            "matrices": 3,
            "dwell": [0.1, 0.3],
            "delay": delay,
            "initial": [-1.0, 1.0],
            "horizon": horizon,
            "complete": True,
        },
        "methods": [
            {"job": "synth_gains", "objective": "standard", "theorem": theorem},
            {"job": "synth_gains", "objective": "report", "theorem": theorem},
        ],
    }


def _stalled(table: Any, label: str) -> int:
    """Runs of the method neither at consensus nor still contracting at the horizon (a
    finite horizon cannot show asymptotic consensus; a stalled run would contradict it)."""
    rows = [r for r in table.to_pylist() if r["method"] == label]
    return sum(1 for r in rows if not r["reached"] and not (r["spread_final"] < r["spread_half"]))


def _figure(summaries: list[dict[str, Any]]) -> Figure:
    """Both campaigns' rates as points with their 95% Wilson intervals."""
    methods = [
        m | {"method": f"{m['method'].removeprefix('synth_gains ')}, {name}"}
        for s, name in zip(summaries, ("no delays", "delays up to 0.1 s"), strict=True)
        for m in s["methods"]
    ]
    fig = rates_figure(methods)
    fig.axes[0].set_title("random complete switching sequences (95% Wilson intervals)", fontsize=9)
    return fig


def _standard_note(standard: list[dict[str, Any]]) -> str:
    """The figure's standard-gain points read like failures: what they mean."""
    broke = sum(m["answers"]["hypotheses_violated"] for m in standard)
    runs = sum(m["tasks"] for m in standard)
    reached = runs - sum(m["no_consensus"]["count"] for m in standard)
    if not broke:
        return ""
    return (
        f"the standard gains (11) break Theorem 1/2's gain conditions in {broke} of {runs} runs "
        f"(their failure rate in the figure), yet {reached} of the {runs} reach consensus: the "
        "conditions are sufficient, not necessary; Example 1 is a sequence where the standard "
        "gains fail"
    )


def _failed(m: dict[str, Any]) -> str:
    """Which verdicts failed in a method's runs, from its answers."""
    a = m["answers"]
    kinds = [
        (a["hypotheses_violated"], "broke the gain conditions"),
        (a["proof_points_failed"], "failed a proof point on the simulated run"),
        (a["untrusted"], "were not trusted as solutions"),
        (a["errors"], "raised"),
    ]
    said = [f"{n} {what}" for n, what in kinds if n]
    return "; ".join(said) if said else "no verdict failed"


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Writes campaign.png and summary.json (the two campaigns' summaries)."""
    seeds, agents, horizon = (6, 4, 30.0) if quick else (200, 8, 60.0)
    summaries, tables, campaigns = [], [], []
    with tempfile.TemporaryDirectory() as scratch:
        for theorem, delay in ((1, [0.0, 0.0]), (2, [0.0, 0.1])):
            campaign = campaign_from_dict(
                _campaign(seeds, agents, delay, theorem, horizon), source=f"theorem{theorem}.toml"
            )
            folder = Path(scratch) / f"theorem{theorem}"
            run_campaign(campaign, folder, scheduler="synchronous" if quick else None)
            tables.append(read_results(folder))
            campaigns.append(campaign)
            summaries.append(summarise(campaign, tables[-1]))
    theorem_rows = [s["methods"][1] for s in summaries]
    standard_rows = [s["methods"][0] for s in summaries]
    stalled = [
        _stalled(t, m.label) for t, c in zip(tables, campaigns, strict=True) for m in c.methods[1:]
    ]
    claims = [
        Claim(
            "Theorem 1 and 2 gains drive every sequentially complete sequence to consensus",
            "report Theorems 1-2",
            all(n == 0 for n in stalled),
            "; ".join(
                f"{m['method']}: {m['no_consensus']['count']} of {m['no_consensus']['of']} "
                f"not yet at consensus at the horizon, {n} of those no longer contracting "
                f"(spread at the end >= at half the horizon); {_failed(m)}"
                for m, n in zip(theorem_rows, stalled, strict=True)
            ),
            note=_standard_note(standard_rows),
        )
    ]
    summary = {
        "campaigns": summaries,
        "standard_no_consensus": [m["no_consensus"] for m in standard_rows],
        "theorem_no_consensus": [m["no_consensus"] for m in theorem_rows],
    }
    save_study(out_dir, {"campaign": _figure(summaries)}, summary, claims)
    return summary
