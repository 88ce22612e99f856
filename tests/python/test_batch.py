"""excav.Batch: n digs stepped together, against the one-dig Simulator.

Lane i of a batch is checked against a Simulator of the same sample
(``lane_scenario(i)``) given the same torques or accommodation, after every
call and to the bit (floats compared by their exact repr): for the external
controller and every built-in one, with lanes in the lockstep kernel and a
lane on the scalar path (a noisy sensor) in the same batch. The views are
numpy arrays over the batch's own memory (no copies, stable addresses); the
state of a lane goes out and back in, through a Simulator too; bad input is
refused with the argument named.
"""

from __future__ import annotations

import copy
import pickle
import time

import pytest

import excav

np = pytest.importorskip("numpy")

# A short dig: in the soil at once, 1.2 s of path and 0.3 s of hold.
SHORT = {"path.duration": 1.2, "path.hold": 0.3}
SOILS = ["soil.k_x=uniform(900,1500)", "soil.k_y=uniform(3000,5000)", "soil.b_y=uniform(3000,5000)"]

# Batch view -> the Simulator's StepState key.
VIEWS = {
    "t": "t",
    "step_index": "step",
    "q": "q",
    "qd": "qd",
    "tau": "tau",
    "tip": "tip",
    "tip_des": "tip_des",
    "tip_cmd": "tip_cmd",
    "force": "force",
    "setpoint": "setpoint",
    "accommodation": "accommodation",
    "depth_err": "depth_err",
    "in_soil": "in_soil",
    "failures": "failures",
}


def _short(name: str = "paper-moving") -> excav.Scenario:
    return excav.Scenario.builtin(name).with_(SHORT)


def _bits(v) -> list[str]:
    """Exact reprs of a value's numbers (lists, numpy rows, bools, ints)."""
    if isinstance(v, (list, tuple)) or (hasattr(v, "shape") and v.shape != ()):
        return [r for x in v for r in _bits(x)]
    if isinstance(v, (bool, np.bool_)):
        return [repr(bool(v))]
    return [repr(float(v))]  # ints too: counts are exact in a float


def _same_lane(batch: excav.Batch, i: int, state) -> None:
    for view, key in VIEWS.items():
        got, want = _bits(getattr(batch, view)[i]), _bits(state[key])
        assert got == want, f"lane {i}: {view} {got} != Simulator's {key} {want}"


def _lockstep(batch: excav.Batch, sims: list, inputs, ks) -> None:
    """Steps the batch and the simulators by the same calls; checks every lane."""
    rng = np.random.default_rng(7)
    for k in ks:
        given = inputs(rng)
        batch.step(k, **given)
        for i, sim in enumerate(sims):
            if sim.finished:
                assert batch.status[i] == excav.Batch.DONE
                continue
            row = {name: v[i] for name, v in given.items()}
            state = sim.step(k, **row)
            _same_lane(batch, i, state)


def _simulators(batch: excav.Batch) -> list:
    return [excav.Simulator(batch.lane_scenario(i)) for i in range(batch.n)]


# --------------------------------------------------------------------------- views


def test_views_are_read_only_zero_copy_and_stay_put():
    b = excav.Batch(_short(), 6, vary=SOILS, seed=3)
    shapes = {"t": (6,), "q": (6, 3), "qd": (6, 3), "tau": (6, 3), "tip": (6, 2),
              "force": (6, 2), "force_sensor": (6, 2), "setpoint": (6, 2),
              "depth_err": (6,), "in_soil": (6,), "failures": (6,), "status": (6,)}
    before = {}
    for name, shape in shapes.items():
        a = np.asarray(getattr(b, name))
        assert a.shape == shape, name
        assert not a.flags.owndata and not a.flags.writeable, name
        before[name] = (a, a.__array_interface__["data"][0])
        with pytest.raises(ValueError):
            a[0] = 0
    q0 = before["q"][0].copy()
    b.step(50)
    for name, (a, addr) in before.items():
        now = getattr(b, name)
        assert now.__array_interface__["data"][0] == addr, f"{name} moved"
    # The arrays taken before the step show the new step (they are live).
    assert not np.array_equal(before["q"][0], q0)
    assert np.all(before["t"][0] == b.t)
    assert np.all(b.step_index == 50)


def test_a_view_first_taken_late_shows_the_current_step():
    # A batch keeps current only the views taken; one taken after 70 steps
    # is written then, and kept from there on.
    b = excav.Batch(_short(), 5, vary=SOILS, seed=4)
    sims = _simulators(b)
    b.step(70)
    for sim in sims:
        sim.step(70)
    for i, sim in enumerate(sims):
        _same_lane(b, i, sim.state)
    b.step(30)
    for i, sim in enumerate(sims):
        _same_lane(b, i, sim.step(30))


def test_a_view_neither_held_nor_read_stops_costing_and_comes_back_current():
    # A view is kept current while an array over it (or a slice of it) is
    # held, or it is read; after 64 calls of step with neither, the batch
    # stops writing it (a program that looked once pays no more); read
    # again, it shows the current step and is kept again.
    import ctypes

    n = 5
    b = excav.Batch(_short(), n, vary=SOILS, seed=4)
    sims = _simulators(b)
    # The q column seen through a raw pointer only: no array over the view
    # is held, so the batch may stop writing it.
    addr = b.q.__array_interface__["data"][0]
    raw = np.ctypeslib.as_array((ctypes.c_double * (3 * n)).from_address(addr))
    held = b.qd  # held, never read through the batch again
    tip_x = b.tip[:, 0]  # a slice holds its view
    assert b.force is not None  # read every call below
    q_at = []
    for _ in range(70):
        b.step()
        b.force
        q_at.append([sim.step()["q"] for sim in sims])
    qd_now = [sim.state["qd"] for sim in sims]
    for i, sim in enumerate(sims):
        assert _bits(held[i]) == _bits(qd_now[i]), f"lane {i}: a held view is live"
        assert _bits(tip_x[i]) == _bits(sim.state["tip"][0]), f"lane {i}: a held slice"
        assert _bits(b.force[i]) == _bits(sim.state["force"]), f"lane {i}: read views"
        # Written through call 64 (the last of 64 with neither), then not.
        stale = [raw[k * n + i] for k in range(3)]
        assert _bits(stale) == _bits(q_at[63][i]), f"lane {i}: q left at call 64"
        assert _bits(stale) != _bits(q_at[69][i])
    for i, sim in enumerate(sims):
        assert _bits(b.q[i]) == _bits(sim.state["q"]), f"lane {i}: read again, current"
    b.step(3)
    for i, sim in enumerate(sims):
        want = sim.step(3)["q"]
        assert _bits([raw[k * n + i] for k in range(3)]) == _bits(want), "kept again"


def test_views_outlive_the_batch():
    b = excav.Batch(_short(), 3)
    b.step(20)
    q = b.q
    want = q.copy()
    del b
    assert np.array_equal(q, want)  # q's base keeps the columns alive


# --------------------------------------------------------------------------- lanes


@pytest.mark.parametrize("controller", ["pd", "compliance", "adaptive"])
def test_lanes_are_simulators_to_the_bit_with_accommodation(controller):
    # Seven random soils; lane 2 has a noisy sensor and runs on the scalar path.
    noise = np.zeros(7)
    noise[2] = 3.0
    b = excav.Batch(_short(), 7, vary={"sensor.noise_std_x": noise}, controller=controller, seed=11)
    b2 = excav.Batch(_short(), 7, vary=SOILS, controller=controller, seed=11)
    for batch in (b, b2):
        sims = _simulators(batch)

        def inputs(rng, n=batch.n):
            # An accommodation of up to 2 cm that changes from call to call.
            return {"accommodation": rng.uniform(-0.02, 0.02, (n, 2))}

        _lockstep(batch, sims, inputs, [1, 1, 3, 40, 1, 200, 7, 500, 1000])
        for i, sim in enumerate(sims):
            m, got = sim.metrics, batch.metrics
            for key in excav.METRICS:
                assert _bits(got[key][i]) == _bits(m[key]), f"lane {i}: {key}"
            assert got["status"][i] == m["status"]


def test_dig_cycle_lanes_are_simulators_to_the_bit():
    # The dig cycle's waypoint path, its offset drawn per lane: lanes on the
    # scalar path (the lane kernel covers the one-pass trench), stepped by
    # the batch as Simulators are.
    sc = excav.Scenario.builtin("dig-cycle").with_({"path.time_scale": 0.05})
    b = excav.Batch(sc, 5, vary={"path.offset_y": np.linspace(-0.02, 0.02, 5)},
                    controller="adaptive", seed=2)
    sims = _simulators(b)
    _lockstep(b, sims, lambda rng: {}, [1, 5, 300, 1, 2000])
    for i, sim in enumerate(sims):
        for key in excav.METRICS:
            assert _bits(b.metrics[key][i]) == _bits(sim.metrics[key]), f"lane {i}: {key}"
    assert len(set(b.metrics["max_normal_err"])) == 5


_PD = excav.Scenario.builtin("paper-moving")
KP, KD = np.array(_PD.get("control.pd.kp")), np.array(_PD.get("control.pd.kd"))


def _hold(q, qd, q0, noise):
    """A joint PD law in Python holding the start pose (the scenario's gains), plus noise."""
    return KP * (q0 - q) - KD * qd + noise


def test_lanes_are_simulators_to_the_bit_with_external_torques():
    b = excav.Batch(_short(), 9, vary=SOILS, controller="external", seed=2)
    sims = _simulators(b)
    q0 = b.q.copy()
    rng = np.random.default_rng(3)
    # The torque is held over k periods: a few at most, with this law.
    for k in [1, 2, 1, 3] * 100 + [1] * 1000:
        noise = rng.normal(0.0, 1.0, (b.n, 3))
        tau = _hold(b.q, b.qd, q0, noise)
        b.step(k, tau=tau)
        for i, sim in enumerate(sims):
            if sim.finished:
                assert b.status[i] == excav.Batch.DONE
                continue
            st = sim.state
            mine = _hold(np.asarray(st["q"]), np.asarray(st["qd"]), q0[i], noise[i])
            assert _bits(mine) == _bits(tau[i])  # the same law saw the same state
            _same_lane(b, i, sim.step(k, tau=mine))
    assert np.all(b.status == excav.Batch.DONE)
    assert np.all(b.step_index == b.n_steps)
    # The held torque is the one given (within the actuator's limit).
    assert np.all(np.abs(b.tau) > 0)


def test_lanes_end_on_their_own_and_the_others_run_on():
    durations = np.array([0.3, 0.6, 0.3, 0.9, 0.6])
    b = excav.Batch(_short(), 5, vary={"path.duration": durations}, seed=1)
    n_steps = np.asarray(b.n_steps)
    assert np.all(n_steps == np.round((durations + SHORT["path.hold"]) / 1e-3))
    b.step(int(n_steps.min()) + 10)
    done = n_steps <= n_steps.min()
    assert np.array_equal(b.status == excav.Batch.DONE, done)
    assert np.all(b.step_index[done] == n_steps[done])
    assert np.all(b.step_index[~done] == n_steps.min() + 10)
    b.step(10**6)
    assert b.finished and np.array_equal(b.step_index, n_steps)
    assert b.metrics["status"] == ["ok"] * 5
    t = b.t.copy()
    b.step(5)  # nothing runs: nothing changes
    assert np.array_equal(b.t, t)


def test_lane_i_is_sweep_sample_i():
    sc = _short()
    swept = excav.sweep(sc, samples=5, seed=9, vary=SOILS, controllers=["pd"])
    b = excav.Batch(sc, 5, vary=SOILS, seed=9, controller="pd")
    for key in ("soil.k_x", "soil.k_y", "soil.b_y"):
        assert [b.lane_scenario(i).get(key) for i in range(5)] == list(swept[key])
    b.step(10**6)
    assert _bits(b.metrics["max_depth_err"]) == _bits(list(swept["pd.max_depth_err"]))


def test_reset_redraws_under_a_seed_and_reproduces():
    sc = _short()
    b = excav.Batch(sc, 4, vary=SOILS, seed=1)
    b.step(300)
    first = b.q.copy()
    b.reset()
    assert np.all(b.step_index == 0)
    b.step(300)
    assert np.array_equal(b.q, first)
    b.reset(seed=5)
    fresh = excav.Batch(sc, 4, vary=SOILS, seed=5)
    assert [b.lane_scenario(i).get("soil.k_x") for i in range(4)] == [
        fresh.lane_scenario(i).get("soil.k_x") for i in range(4)
    ]
    b.step(300)
    fresh.step(300)
    assert np.array_equal(b.q, fresh.q)
    assert not np.array_equal(b.q, first)
    # One lane alone: only it goes back.
    b.reset(lanes=[2])
    assert list(b.step_index) == [300, 300, 0, 300]


# --------------------------------------------------------------------------- state


@pytest.mark.parametrize("controller", ["compliance", "external"])
def test_lane_state_out_and_back_in_steps_on_to_the_same_bits(controller):
    b = excav.Batch(_short(), 5, vary=SOILS, controller=controller, seed=4)
    q0 = b.q.copy()

    def drive(steps):
        for _ in range(steps):  # external: the PD law in Python, a period at a time
            b.step(1, **({"tau": _hold(b.q, b.qd, q0, 0.0)} if controller == "external" else {}))

    drive(400)
    saved = b.get_state()
    one = b.get_state(3)
    assert isinstance(one, excav.SimulatorState) and one.step_index == 400
    b.step(40)  # external: the last torque held
    after = {v: getattr(b, v).copy() for v in VIEWS}
    b.set_state(saved)
    assert np.all(b.step_index == 400)
    b.step(40)
    for v in VIEWS:
        assert _bits(getattr(b, v)) == _bits(after[v]), v
    # Into a Simulator of the lane's scenario, a copy and a pickle of it.
    for state in (one, copy.deepcopy(one), pickle.loads(pickle.dumps(one))):
        sim = excav.Simulator(b.lane_scenario(3))
        sim.set_state(state)
        _same_lane(b, 3, sim.step(40))
    # And a Simulator's state into a lane.
    sim = excav.Simulator(b.lane_scenario(1))
    sim.step(12, **({"tau": _hold(b.q[1], b.qd[1], b.q[1], 0.0)} if controller == "external" else {}))
    b.set_state(sim.get_state(), lanes=1)
    assert b.step_index[1] == 12 and b.step_index[0] == 440
    _same_lane(b, 1, sim.state)
    b.step(5)
    _same_lane(b, 1, sim.step(5))


def test_state_of_another_scenario_is_refused():
    b = excav.Batch(_short(), 3, vary=SOILS, seed=4)
    other = excav.Simulator(_short("paper-fixed")).get_state()
    with pytest.raises(excav.ParameterError, match="state"):
        b.set_state(other, lanes=0)
    with pytest.raises(excav.ParameterError, match="state"):
        b.set_state([b.get_state(0)], lanes=[0, 1])


# --------------------------------------------------------------------------- input


def test_bad_input_names_the_argument():
    sc = _short()
    cases = [
        (lambda: excav.Batch(sc, 0), "n"),
        (lambda: excav.Batch(sc, -3), "n"),
        (lambda: excav.Batch(sc, 2, controller="nope"), "controller"),
        (lambda: excav.Batch(sc, 2, lanes=3), "lanes"),
        (lambda: excav.Batch(sc, 2, threads=0), "threads"),
        (lambda: excav.Batch(sc, 2, vary={"soil.k_x": np.ones(3)}), "soil.k_x"),
        (lambda: excav.Batch(sc, 2, vary={"soil.k_x": np.array([1.0, -5.0])}), "soil.k_x"),
        (lambda: excav.Batch(sc, 2, vary={"soil.nope": np.ones(2)}), "soil.nope"),
        (lambda: excav.Batch(sc, 2, vary=["soil.k_x=uniform(2,1)"]), "soil.k_x"),
    ]
    for make, name in cases:
        with pytest.raises(excav.ParameterError, match=name.replace(".", r"\.")):
            make()
    ext = excav.Batch(sc, 4, controller="external")
    pd = excav.Batch(sc, 4, controller="pd")
    bad_steps = [
        (ext, {"tau": np.zeros((4, 2))}, r"tau.*\(4, 3\)"),
        (ext, {"tau": np.zeros((3, 3))}, r"tau.*\(4, 3\)"),
        (ext, {"tau": np.zeros((4, 3), dtype=np.float32)}, "tau.*float64"),
        (ext, {"tau": np.full((4, 3), np.nan)}, "tau.*finite"),
        (ext, {"tau": np.array([[0, 0, 0]] * 3 + [[0, np.inf, 0]])}, "tau.*lane 3"),
        (pd, {"tau": np.zeros((4, 3))}, "tau.*external"),
        (pd, {"accommodation": np.zeros((4, 3))}, r"accommodation.*\(4, 2\)"),
        (pd, {"accommodation": [[0, 0]] * 4 + [[1, 1]]}, "accommodation"),
        (pd, {"accommodation": np.full((4, 2), np.nan)}, "accommodation.*finite"),
        (pd, {"k": -1}, "k"),
        (pd, {"k": 1.5}, "k"),
    ]
    for batch, kwargs, match in bad_steps:
        before = batch.step_index.copy()
        with pytest.raises(excav.ParameterError, match=match):
            batch.step(**kwargs)
        assert np.array_equal(batch.step_index, before)  # nothing stepped
    for bad in (4, -1, [0, 9], "all"):
        with pytest.raises(excav.ParameterError, match="lanes"):
            pd.get_state(bad)
        with pytest.raises(excav.ParameterError, match="lanes"):
            pd.reset(lanes=bad)
    # Nested lists serve as well as arrays.
    pd.step(2, accommodation=[[0.01, 0.0]] * 4)
    assert np.all(pd.step_index == 2)


def test_ctrl_c_interrupts_a_long_batch_step(sigint_soon):
    b = excav.Batch(_short().with_({"path.duration": 1e5}), 64, threads=2)
    with pytest.raises(KeyboardInterrupt):
        b.step(10**9)
    assert time.monotonic() - sigint_soon["t"] < 1.0
    steps = b.step_index.copy()
    assert np.all(steps == steps[0]) and 0 < steps[0] < b.n_steps[0]
    b.step(3)  # a whole step: it goes on
    assert np.all(b.step_index == steps + 3)
