"""The batched evaluation the search runs on: each row is the trajectory its decision vector
gives alone, and it obeys the kinematics (eq. 1) in every row and at every node."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from companion.config import Scenario
from companion.geometry import body_to_ned
from companion.planner import PlanResult, problem_from_scenario
from companion.planner.kinematics import LIMIT_PROFILE, evaluate
from companion.planner.reference import uniform_basis

FIELDS = ("position", "velocity", "accel", "speed", "arc_m", "t_s", "pitch", "yaw_rate", "body",
          "surge_accel", "water", "yaw")
ROUNDING = 1e-12  # of a field's largest magnitude: rounding, and nothing else


def _batch(plan_result: PlanResult, rows: int) -> np.ndarray:
    """The plan's decision vector and ``rows - 1`` perturbations of it, (rows, P)."""
    assert plan_result.params is not None
    rng = np.random.default_rng(5)
    theta = np.repeat(plan_result.params[None], rows, axis=0)
    theta[1:] *= 1.0 + 1e-2 * rng.standard_normal(theta[1:].shape)
    return theta


@pytest.mark.parametrize("heading", ["zero-sway", "quintic"])
@pytest.mark.parametrize("repairs", [0, 4])
def test_a_row_of_a_batch_is_the_row_evaluated_alone(paper: Scenario, paper_plan: PlanResult,
                                                     heading: str, repairs: int) -> None:
    # the search reads a result's terms from the row of the batch that held it. Equal to
    # rounding, not bit for bit: BLAS need not sum a product the same way for one row as
    # for seven (on an AMD EPYC's OpenBLAS the positions differ in their last bit, 2e-17
    # of their size, and the derived fields by up to 7e-15; on an Intel Xeon they were
    # equal). The rows differ from each other by 1 %: a row mixed up is far outside this
    problem = problem_from_scenario(paper)
    problem = problem.with_options(dataclasses.replace(problem.options, heading=heading))
    basis = uniform_basis(problem.options.nodes, problem.options.harmonics)
    theta = _batch(paper_plan, 7)
    batch = evaluate(problem, basis, theta, repairs, LIMIT_PROFILE)
    for i in range(theta.shape[0]):
        alone = evaluate(problem, basis, theta[i], repairs, LIMIT_PROFILE)
        for name in FIELDS:
            want = getattr(alone, name)[0]
            scale = float(np.nanmax(np.abs(want))) if np.isfinite(want).any() else 1.0
            np.testing.assert_allclose(getattr(batch, name)[i], want, rtol=0.0,
                                       atol=ROUNDING * scale, err_msg=f"{name}, row {i}")


@pytest.mark.parametrize("heading", ["zero-sway", "quintic"])
def test_every_row_obeys_the_kinematics_at_every_node(paper: Scenario, paper_plan: PlanResult,
                                                      heading: str) -> None:
    problem = problem_from_scenario(paper)
    problem = problem.with_options(dataclasses.replace(problem.options, heading=heading))
    kin = evaluate(problem, uniform_basis(problem.options.nodes, problem.options.harmonics),
                   _batch(paper_plan, 6))
    # p_dot = R(yaw, pitch) [u, v, w] + c, with p_dot the ground velocity along the path
    ground = body_to_ned(kin.yaw, kin.pitch, kin.body) + problem.current_ned_mps
    np.testing.assert_allclose(ground, kin.velocity, atol=1e-9)
    np.testing.assert_allclose(kin.water, kin.velocity - problem.current_ned_mps, atol=1e-12)
    # the ground speed is the profile's, along the path's tangent (the positions' slope)
    np.testing.assert_allclose(np.linalg.norm(kin.velocity, axis=-1), kin.speed, rtol=1e-12)
    step = np.diff(kin.position, axis=1)
    chord = step / np.linalg.norm(step, axis=-1, keepdims=True)
    mid = kin.velocity[:, 1:] + kin.velocity[:, :-1]
    mid /= np.linalg.norm(mid, axis=-1, keepdims=True)
    assert float(np.min(np.einsum("bnd,bnd->bn", chord, mid))) > 0.999
    if heading == "zero-sway":
        np.testing.assert_allclose(kin.body[..., 1], 0.0, atol=1e-12)
