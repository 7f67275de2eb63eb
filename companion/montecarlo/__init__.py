"""Monte Carlo campaigns: the paper's Section IV experiments, planned (and flown).

    spec = CampaignSpec(experiments=("standard", "1", "2", "3"), runs=100, seed=1)
    rows = run_campaign(scenario, spec, workers=2)      # or dask_address="tcp://..."
    summary = summarise(rows)
    save_fig6(rows, "fig6.png")
"""

from companion.montecarlo.campaign import CampaignError, CampaignSpec, run_campaign, run_one
from companion.montecarlo.draws import EXPERIMENTS, Draw, draw
from companion.montecarlo.summary import summarise

__all__ = ["EXPERIMENTS", "CampaignError", "CampaignSpec", "Draw", "draw", "run_campaign",
           "run_one", "summarise"]
