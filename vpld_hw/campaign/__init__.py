"""Experiment campaigns: grids of task runs, run once each, resumably, on a local pool or Dask.

``config`` reads and checks a campaign TOML (a grid of tasks x controllers x
architectures x options x seeds); ``runner`` runs it into a campaign directory;
``report`` turns a campaign directory into the reproduction report.
"""

from .config import Campaign, Cell, load_campaign, shipped_campaigns
from .runner import code_version, run_campaign

__all__ = ["Campaign", "Cell", "code_version", "load_campaign", "run_campaign", "shipped_campaigns"]
