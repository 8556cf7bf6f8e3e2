"""The scenario's faults section: kinds, probabilities, sizes, and every mistake named by field."""

from __future__ import annotations

import pytest

from megapick.errors import ScenarioError
from megapick.model.scenario import load_scenario, parse_scenario
from megapick.model.scenario.fault_section import DEFAULT_NOISE, DEFAULT_NUDGE, FAULT_KINDS, FaultSpec


def _parse(faults):
    return parse_scenario({"random": {"count": 2}, "faults": faults}, source="f.yaml")


def test_faults_are_read_with_their_defaults():
    s = _parse([{"kind": "slip", "probability": 0.3}, {"kind": "nudge"}, {"kind": "weak_grasp", "gap": 0.006}])
    assert s.faults == (
        FaultSpec("slip", 0.3),
        FaultSpec("nudge", 1.0, DEFAULT_NUDGE),
        FaultSpec("weak_grasp", 1.0, gap=0.006),
    )
    assert _parse(None).faults == () and parse_scenario({"random": {"count": 1}}, source="f.yaml").faults == ()


def test_a_noisy_frame_has_its_own_default_size():
    s = _parse([{"kind": "noisy_frame"}, {"kind": "nudge", "distance": [0.012, 0.013]}])
    assert s.faults == (FaultSpec("noisy_frame", 1.0, DEFAULT_NOISE), FaultSpec("nudge", 1.0, (0.012, 0.013)))
    assert _parse([{"kind": "noisy_frame", "distance": [0.001, 0.002]}]).faults[0].distance == (0.001, 0.002)


def test_the_shipped_fault_scenario_has_every_kind():
    s = load_scenario("scenarios/faults.yaml")
    assert {f.kind for f in s.faults} == set(FAULT_KINDS)


@pytest.mark.parametrize(
    ("faults", "field", "problem"),
    [
        ([{"kind": "gremlin"}], "faults[0].kind", "must be one of"),
        ([{}], "faults[0].kind", "missing"),
        ([{"kind": "slip", "probability": 1.5}], "faults[0].probability", "<= 1"),
        ([{"kind": "slip", "probability": "often"}], "faults[0].probability", "number"),
        ([{"kind": "slip"}, {"kind": "slip"}], "faults[1].kind", "given twice"),
        ([{"kind": "slip", "distance": [0.01, 0.02]}], "faults[0].distance", "only a nudge and a noisy_frame"),
        ([{"kind": "nudge", "distance": [0.02, 0.01]}], "faults[0].distance", "min must not exceed max"),
        ([{"kind": "nudge", "distance": [0.01, 0.5]}], "faults[0].distance[1]", "<= 0.1"),
        ([{"kind": "nudge", "distance": 0.01}], "faults[0].distance", "[min, max]"),
        ([{"kind": "slip", "gap": 0.004}], "faults[0].gap", "only a weak_grasp"),
        ([{"kind": "weak_grasp", "gap": 0.05}], "faults[0].gap", "<= 0.03"),
        ([{"kind": "slip", "when": "now"}], "faults[0].when", "unknown key"),
        ({"kind": "slip"}, "faults", "expected a list"),
    ],
)
def test_mistakes_are_named_by_field(faults, field, problem):
    with pytest.raises(ScenarioError) as e:
        _parse(faults)
    assert e.value.field == field and problem in str(e.value)
