"""Simulator state: get_state / set_state and copy reproduce a dig to the bit.

Every check compares a branch against the uninterrupted original, record by
record, with the floats' exact bits (repr), across the paper's controllers,
soils that carry state (layers, the rock, carving, FEE), sensor and actuator
dynamics, and the external controller's held torque.
"""

from __future__ import annotations

import copy
import pickle

import pytest

import excav

# Scenario variants whose future depends on internal state beyond q and q̇.
VARIANTS = {
    "pd": ("paper-moving", {}, "pd"),
    "compliance": ("paper-moving", {}, "compliance"),
    "adaptive": ("paper-moving", {}, "adaptive"),
    "fixed set point": ("paper-fixed", {}, "compliance"),
    "layers and rock": ("layered-rock", {}, "compliance"),
    "carving, two passes": ("two-pass", {}, "pd"),
    "fee": ("paper-moving", {"soil.model": "fee"}, "pd"),
    "sensor and actuator": (
        "paper-moving",
        {
            "sensor.noise_std_x": 2.0,
            "sensor.bandwidth_hz": 30.0,
            "sensor.rate_hz": 250.0,
            "arm.motor_tau": 0.01,
            "arm.viscous_friction": [1.0, 1.0, 0.1],
        },
        "pd",
    ),
}


def _scenario(name: str, sets: dict) -> excav.Scenario:
    sc = excav.Scenario.builtin(name).with_({"path.duration": 4.0, "path.hold": 1.0})
    return sc.with_(sets) if sets else sc


def _bits(state: dict) -> dict:
    """A record with every float as its exact repr (NaN-safe, -0.0 kept)."""
    return {k: repr(v) for k, v in state.items()}


def _steps(sim: excav.Simulator, n: int) -> list[dict]:
    return [_bits(sim.step()) for _ in range(n)]


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_set_state_of_get_state_steps_on_to_the_same_bits(variant: str) -> None:
    name, sets, ctrl = VARIANTS[variant]
    sc = _scenario(name, sets)
    sim = excav.Simulator(sc, controller=ctrl)
    sim.step(1500)  # into the soil
    snap = sim.get_state()
    assert snap.step_index == sim.step_index == 1500 and snap.t == sim.t
    assert snap.state == sim.state
    ahead = _steps(sim, 700)
    # Back on the same simulator, and on a fresh one of the same scenario.
    sim.set_state(snap)
    assert sim.step_index == 1500
    assert _steps(sim, 700) == ahead
    other = excav.Simulator(sc, controller=ctrl)
    other.set_state(snap)
    assert _steps(other, 700) == ahead
    assert other.metrics == sim.metrics


def test_copy_and_deepcopy_branch_independently() -> None:
    sc = _scenario("paper-moving", {})
    sim = excav.Simulator(sc, controller="compliance")
    sim.step(1200)
    shallow, deep = copy.copy(sim), copy.deepcopy(sim)
    assert shallow is not sim and deep is not sim
    ahead = _steps(sim, 500)
    assert _steps(shallow, 500) == ahead
    assert _steps(deep, 500) == ahead
    # Stepping a copy does not move the original.
    at = sim.step_index
    shallow.step(10)
    assert sim.step_index == at and shallow.step_index == at + 10


def test_external_torque_and_failure_are_part_of_the_state() -> None:
    sc = _scenario("paper-moving", {})
    sim = excav.Simulator(sc, controller="external")
    sim.step(5, tau=[200.0, 50.0, 1.0])
    snap = sim.get_state()
    held = _steps(sim, 3)  # the last torque is held
    sim.set_state(snap)
    assert _steps(sim, 3) == held
    # A failed run stays failed in its snapshot.
    with pytest.raises(excav.SimulationError):
        sim.step(20_000, tau=[1e6, -1e6, 1e6])
    failed = sim.get_state()
    fresh = excav.Simulator(sc, controller="external")
    fresh.set_state(failed)
    with pytest.raises(excav.SimulationError):
        fresh.step(tau=[0.0, 0.0, 0.0])
    assert fresh.metrics["status"] == sim.metrics["status"] != "running"


def test_a_snapshot_is_immutable_and_copies_to_itself() -> None:
    sim = excav.Simulator(_scenario("paper-moving", {}), controller="pd")
    snap = sim.get_state()
    sim.step(50)
    assert snap.step_index == 0
    assert copy.copy(snap) is snap and copy.deepcopy(snap) is snap
    assert "SimulatorState" in repr(snap) and "step=0" in repr(snap)
    with pytest.raises(AttributeError):
        snap.t = 1.0  # type: ignore[misc]


def test_set_state_refuses_other_scenarios_and_other_types() -> None:
    sc = _scenario("paper-moving", {})
    pd = excav.Simulator(sc, controller="pd")
    comp = excav.Simulator(sc, controller="compliance")
    soft = excav.Simulator(sc.with_({"soil.k_x": 600.0}), controller="pd")
    for other in (comp, soft):
        with pytest.raises(excav.ParameterError) as e:
            other.set_state(pd.get_state())
        assert e.value.key == "state" and "another scenario or controller" in str(e.value)
    with pytest.raises(TypeError, match="SimulatorState"):
        pd.set_state({"t": 0.0})  # type: ignore[arg-type]
    # The refused calls changed nothing.
    assert comp.step_index == soft.step_index == 0


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_pickles_of_a_simulator_and_of_a_snapshot_step_on_to_the_same_bits(variant: str) -> None:
    name, sets, ctrl = VARIANTS[variant]
    sim = excav.Simulator(_scenario(name, sets), controller=ctrl)
    sim.step(1500)
    blob, snap_blob = pickle.dumps(sim), pickle.dumps(sim.get_state())
    ahead = _steps(sim, 700)
    for restored in (pickle.loads(blob), excav.Simulator(sim.scenario, controller=ctrl)):
        if restored.step_index == 0:
            restored.set_state(pickle.loads(snap_blob))
        assert restored.step_index == 1500 and restored.scenario == sim.scenario
        assert _steps(restored, 700) == ahead
        assert restored.metrics == sim.metrics


def test_a_failed_simulator_pickles_with_its_failure() -> None:
    sim = excav.Simulator(_scenario("paper-moving", {}), controller="external")
    with pytest.raises(excav.SimulationError) as first:
        sim.step(20_000, tau=[1e6, -1e6, 1e6])
    back = pickle.loads(pickle.dumps(sim))
    with pytest.raises(excav.SimulationError) as again:
        back.step(tau=[0.0, 0.0, 0.0])
    assert str(again.value) == str(first.value)
    assert back.metrics == sim.metrics


def test_a_pickle_that_does_not_fit_is_refused() -> None:
    sim = excav.Simulator(_scenario("paper-moving", {}), controller="pd")
    f, (text, state, failure) = sim.__reduce__()
    with pytest.raises(excav.ParameterError) as e:
        f(text, state[:-8], failure)
    assert e.value.key == "state"
    with pytest.raises(excav.ParameterError):
        f(text, state + bytes(8), failure)
    with pytest.raises(excav.ParameterError):
        f(text, b"\x00" * len(state), failure)
    # The state of a compliance dig read into a pd scenario.
    comp = excav.Simulator(sim.scenario, controller="compliance")
    comp.step(10)
    _, (comp_text, comp_state, _) = comp.__reduce__()
    assert comp_text != text
    with pytest.raises(excav.ParameterError):
        f(text, comp_state, None)


def test_step_returns_a_read_only_mapping_of_that_step() -> None:
    from collections.abc import Mapping

    sim = excav.Simulator(_scenario("paper-moving", {}), controller="pd")
    st = sim.step()
    assert isinstance(st, Mapping) and isinstance(st, excav.StepState)
    assert list(st) == st.keys() == list(sim.state) and len(st) == len(sim.state)
    assert st == sim.state and st.to_dict() == sim.state
    assert dict(st.items()) == sim.state and st.values() == list(sim.state.values())
    assert st["step"] == 1 and "tip" in st and "nope" not in st
    assert st.get("nope") is None and st.get("nope", 5) == 5 and st.get("t") == sim.t
    with pytest.raises(KeyError, match='did you mean "tip"'):
        st["tipp"]
    with pytest.raises(TypeError):
        st["t"] = 0.0  # type: ignore[index]
    sim.step(10)
    assert st["step"] == 1 and st != sim.state  # a step's own values
    assert "StepState" in repr(st)
