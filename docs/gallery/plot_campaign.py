"""
Run a small verification campaign
=================================

One network proves little: a campaign draws many random switching networks and runs the same
synthesise-simulate-verify task on each, on Dask: here a LocalCluster of two in-process workers
whose address is handed to :func:`~optcoord.campaign.engine.run_campaign`, as the address of any
cluster would be.  (``run_campaign(campaign, out, workers=2)`` starts worker processes itself;
in a script of your own, call it under ``if __name__ == "__main__":``.)  Each task is a pure
function of the campaign and its seed, so any row can be reproduced alone.  This campaign
compares the report's standard gains (11) with Theorem 2's gains on random delayed networks of
six agents, and reads the Parquet results back with pyarrow.
"""

import os
import tempfile

import matplotlib.pyplot as plt
import numpy as np
from dask.distributed import LocalCluster

from optcoord.campaign.engine import run_campaign
from optcoord.campaign.rows import read_results
from optcoord.campaign.spec import campaign_from_dict
from optcoord.campaign.summary import summarise

QUICK = os.environ.get("OPTCOORD_DOCS_QUICK") == "1"
campaign = campaign_from_dict(
    {
        "campaign": {"seeds": 6 if QUICK else 40, "name": "gallery"},
        "generator": {
            "family": "erdos_renyi",
            "agents": 6,
            "p": 0.3,
            "matrices": 3,
            "delay": [0.0, 0.05],
            "horizon": 10.0,
        },
        "methods": [
            {"job": "synth_gains", "theorem": 2, "objective": "standard", "label": "standard (11)"},
            {"job": "synth_gains", "theorem": 2, "objective": "balanced", "label": "Theorem 2"},
        ],
    }
)

# in-process workers; the dashboard (the workers' logs and call stacks) on loopback only
cluster = LocalCluster(
    n_workers=2, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0"
)
with cluster, tempfile.TemporaryDirectory() as out:
    outcome = run_campaign(campaign, out, scheduler=cluster.scheduler_address)
    table = read_results(out)
print(outcome)

# %%
# The summary: per method, the share of tasks whose verdicts all held (with a Wilson
# interval) and of runs that did not reach consensus.
summary = summarise(campaign, table)
for entry in summary["methods"]:
    failure = entry["failure"]
    print(
        f"{entry['method']:14s} {entry['tasks']} tasks, verdicts failed in {failure['count']} "
        f"(rate {failure['rate']:.2f}, 95% interval {failure['ci95'][0]:.2f}-"
        f"{failure['ci95'][1]:.2f}); no consensus in {entry['no_consensus']['count']}"
    )

# %%
# The standard gains break Theorem 2's conditions on every network, so the theorem promises
# nothing for them - yet these runs reached consensus all the same: the conditions are
# sufficient, not necessary.  Final spreads, network by network (each dot one seed):
rows = table.to_pydict()
fig, ax = plt.subplots(figsize=(6, 3.4))
for k, entry in enumerate(summary["methods"]):
    pick = [i for i, m in enumerate(rows["method"]) if m == entry["method"]]
    spread = np.maximum([rows["spread_final"][i] for i in pick], 1e-16)
    held = [rows["holds"][i] for i in pick]
    ax.scatter(
        np.full(len(pick), k) + np.linspace(-0.15, 0.15, len(pick)),
        spread,
        c=["tab:green" if h else "tab:red" for h in held],
        s=18,
    )
ax.set_yscale("log")
ax.set_xticks(range(len(summary["methods"])), [e["method"] for e in summary["methods"]])
ax.set_ylabel("final spread")
ax.set_title("green: every verdict held; red: some failed", fontsize=10)
fig.tight_layout()
