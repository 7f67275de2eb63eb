from __future__ import annotations

from pathlib import Path

import pytest

from companion.config import Scenario, load_scenario
from companion.planner import PlanResult, plan, problem_from_scenario

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "configs" / "paper.toml"


@pytest.fixture(scope="session")
def paper() -> Scenario:
    return load_scenario(PAPER)


@pytest.fixture(scope="session")
def paper_plan(paper: Scenario) -> PlanResult:
    return plan(problem_from_scenario(paper))
