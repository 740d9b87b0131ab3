"""Verification campaigns: thousands of synthesise-simulate-verify tasks over random
switching networks, run on Dask (:mod:`optcoord.campaign.engine`), with Parquet results and a
summary.  Campaign files are described in docs/campaigns.md.

May import the jobs and everything below them; never :mod:`optcoord.cli` or the studies.
"""
