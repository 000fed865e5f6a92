"""How a run ended is one :class:`~blfcontrol.records.Outcome`, the same on every path: the
compiled loops return its codes, the reference loops name it, and ``meta["outcome"]`` records it."""

from __future__ import annotations

import pytest

import blfcontrol as bc
from blfcontrol.records import Outcome

PAPER = bc.paper_scenario()
SAMPLED = bc.load_scenario("paper_sampled")

CASES = {
    "completed": (PAPER.replace(duration=1.0), Outcome.COMPLETED),
    # 500 N*m on joint 1 against a 10 N*m actuator: the error reaches the bound, the event stops the run
    "bound event": (PAPER.replace(duration=2.0, disturbances=(
        bc.TorqueDisturbance(joints=(1,), torque=[500.0], start=0.5, end=1.5),)), Outcome.BOUND_REACHED),
    "sampled completed": (SAMPLED.replace(duration=0.5), Outcome.COMPLETED),
    # an encoder dropout in stop mode: the controller rejects the first NaN reading
    "reading rejected": (SAMPLED.replace(duration=0.5, fault_mode="stop", sensor=bc.Encoder(
        faults=(bc.EncoderFault(joint=2, kind="dropout", start=0.1, end=0.2),))), Outcome.READING_REJECTED),
    # e(0) = 6.993 deg read by a 100-count encoder (3.6 deg a count): q(0) = -6.993 deg reads as
    # -7.2 deg, outside the 7 deg bound, so the controller cannot start
    "could not start": (SAMPLED.replace(duration=0.5, e0=0.999 * SAMPLED.Delta, sensor=bc.Encoder(counts_per_rev=100)),
                        Outcome.COULD_NOT_START),
}


@pytest.mark.parametrize("case", list(CASES))
def test_every_path_records_the_same_outcome(case: str) -> None:
    sc, expect = CASES[case]
    fast, ref = bc.simulate(sc), bc.simulate(sc, fast=False)
    assert fast.meta["path"] == "fast" and ref.meta["path"] == "reference"
    assert fast.meta["outcome"] == ref.meta["outcome"] == expect.name.lower(), (fast.status, ref.status)
    assert fast.completed == ref.completed == (expect is Outcome.COMPLETED)
    assert fast.status == ref.status  # the same words too


def test_outcome_codes_are_distinct_and_stable() -> None:
    """The codes are the compiled loops' return values: one meaning each, on every path (an
    alias, a second name for a code, would hide from iteration: the members are counted too)."""
    assert {name: int(o) for name, o in Outcome.__members__.items()} == {
        "COMPLETED": 0, "BOUND_REACHED": 1, "SOLVER_FAILED": 2, "STALLED": 3, "NONFINITE": 4,
        "READING_REJECTED": 5, "COULD_NOT_START": 6, "PAUSED": 7, "INTERRUPTED": 8}
    assert len(Outcome.__members__) == len(list(Outcome))
