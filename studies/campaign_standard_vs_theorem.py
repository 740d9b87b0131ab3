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

import numpy as np
from matplotlib.figure import Figure

from optcoord.campaign.engine import run_campaign
from optcoord.campaign.rows import read_results
from optcoord.campaign.spec import campaign_from_dict
from optcoord.campaign.summary import summarise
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
    fig = Figure(figsize=(6.5, 3.6))
    ax = fig.subplots()
    labels, rates, errs = [], [], []
    for s in summaries:
        for m in s["methods"]:
            c = m["no_consensus"]
            labels.append(m["method"].replace("synth_gains ", "").replace(" ", "\n"))
            rates.append(c["rate"] or 0.0)
            lo, hi = c["ci95"]
            errs.append([max(0.0, (c["rate"] or 0.0) - lo), max(0.0, hi - (c["rate"] or 0.0))])
    ax.bar(range(len(rates)), rates, yerr=np.array(errs).T, capsize=4)
    ax.set_xticks(range(len(rates)), labels, fontsize=7)
    ax.set_ylabel("share without consensus")
    ax.set_ylim(0, 1)
    ax.set_title("random complete switching sequences (95% Wilson intervals)", fontsize=10)
    fig.tight_layout()
    return fig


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
                f"(spread at the end >= at half the horizon); {m['failure']['count']} with "
                "some verdict failed (see summary.json's worst cases)"
                for m, n in zip(theorem_rows, stalled, strict=True)
            ),
        )
    ]
    summary = {
        "campaigns": summaries,
        "standard_no_consensus": [m["no_consensus"] for m in standard_rows],
        "theorem_no_consensus": [m["no_consensus"] for m in theorem_rows],
    }
    save_study(out_dir, {"campaign": _figure(summaries)}, summary, claims)
    return summary
