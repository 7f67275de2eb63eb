"""The files a scenario names (``[sim].vehicle_file``, the signing keys), found beside it.

A name in a scenario is relative to the scenario file's folder, as a config's paths
should be, whatever the working folder; an absolute one is kept as it is.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from companion.config import Scenario


def beside_config(scenario: Scenario, name: str) -> Path:
    """A file a scenario names (``vehicle_file``, a ``signing_key_file``): relative to the
    scenario file's folder, absolute as it is."""
    path = Path(name)
    return path if path.is_absolute() else Path(scenario.source_path).parent / path


def with_absolute_files(scenario: Scenario) -> Scenario:
    """``scenario`` with the files it names made absolute, for a copy of it written
    elsewhere (a campaign's run in a temporary folder) to find them."""
    sim = dict(scenario.sim)
    for key in ("vehicle_file", "signing_key_file"):
        if isinstance(sim.get(key), str) and sim[key]:
            sim[key] = str(beside_config(scenario, sim[key]).absolute())
    comp = scenario.companion
    if comp.signing_key_file:
        comp = dataclasses.replace(comp, signing_key_file=str(
            beside_config(scenario, comp.signing_key_file).absolute()))
    return dataclasses.replace(scenario, sim=sim, companion=comp)
