"""Property-based tests (Hypothesis): random scenario files give a run or a clear error."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import blfcontrol as bc
from blfcontrol.scenario_file import scenario_from_dict

BASE = tomllib.loads((Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml").read_text())
PATHS = [(t, k) for t, v in BASE.items() if isinstance(v, dict) for k in v] + [(k, None) for k in BASE]
PATHS += [("initial", "error_rad"), ("simulation", "seed"), ("sensor", "noise_std_rad"), ("actuator", "rate_limit_Nm_s"),
          ("controller", "barrier"), ("simulation", "plant"), ("nonsense", None), ("bound", "Delta")]

values = st.one_of(
    st.none(), st.booleans(), st.integers(-10, 70000), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8), st.lists(st.floats(-10, 10), max_size=6),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=2, max_size=2),
    st.sampled_from(["log", "tan", "none", "sampled", "continuous", "mujoco", "two_link", "ur5"]),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edits=st.lists(st.tuples(st.sampled_from(PATHS), values), min_size=1, max_size=4))
def test_random_scenario_files_run_or_fail_clearly(edits: list) -> None:
    data = copy.deepcopy(BASE)
    for (table, key), value in edits:
        if value is None:  # delete
            if key is None:
                data.pop(table, None)
            elif isinstance(data.get(table), dict):
                data[table].pop(key, None)
            continue
        if key is None:
            data[table] = value
        else:
            if not isinstance(data.get(table), dict):
                data[table] = {}
            data[table][key] = value
    try:
        scenarios = scenario_from_dict(data, source="random.toml")
    except bc.ConfigurationError as exc:
        assert str(exc).startswith("random.toml: ") and len(str(exc)) < 600
        return
    for sc in scenarios:
        try:
            r = bc.simulate(sc.replace(duration=min(sc.duration, 0.05)))
        except bc.BlfControlError:
            continue  # a typed, explained failure (e.g. strict mode at a crossing)
        assert r.t.size >= 1 and np.all(np.isfinite(r.t))
