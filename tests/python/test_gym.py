"""excav.gym: the gymnasium environments excav/Dig-v0 (DigEnv, DigVectorEnv)."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import pytest

gymnasium = pytest.importorskip("gymnasium")
np = pytest.importorskip("numpy")

import excav  # noqa: E402
import excav.gym as xg  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

# 2 s of path and 0.5 s of hold: 2,500 control periods, 250 env steps at frame_skip 10.
SHORT = {"path.duration": 2, "path.hold": 0.5}
SOILS = ["soil.k_x=*uniform(0.7,1.3)", "soil.k_y=*uniform(0.7,1.3)", "soil.b_x=*uniform(0.7,1.3)"]


@pytest.fixture(scope="module")
def sc() -> excav.Scenario:
    return excav.Scenario.builtin("paper-moving").with_(SHORT)


def make_vec(n: int, **kw):
    return gymnasium.make_vec(xg.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def actions(n_steps: int, shape, seed: int = 0, bound: float = 0.01) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-bound, bound, (n_steps, *shape))


def rollout(env, acts, seed=None):
    """Observations (reset first) and rewards of `env` under `acts`, until the episode ends."""
    obs, _ = env.reset(seed=seed)
    out, rewards = [obs], []
    for a in acts:
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if np.any(term) or np.any(trunc):
            break
    return np.array(out), np.array(rewards)


def test_importing_excav_leaves_gymnasium_out_and_the_error_names_the_extra():
    code = (
        "import sys, excav; assert 'gymnasium' not in sys.modules, 'excav imported gymnasium'\n"
        "sys.modules['gymnasium'] = None\n"
        "try:\n    import excav.gym\nexcept ImportError as e:\n    print(e)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert "excav[gym]" in p.stdout


def test_check_env_passes_without_warnings(sc):
    env = gymnasium.make(xg.ENV_ID, scenario=sc)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    assert env.observation_space.dtype == np.float64 and env.observation_space.shape == (12,)
    assert env.action_space.shape == (2,) and np.all(env.action_space.high == 0.1)


def test_torque_mode_check_env_warns_only_that_the_box_is_not_normalised(sc):
    env = gymnasium.make(xg.ENV_ID, scenario=sc, action="torque")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    messages = [str(w.message) for w in caught]
    assert len(messages) == 1 and "normalized" in messages[0], messages


def test_make_vec_shapes_and_lanes_equal_single_envs_bitwise(sc):
    n = 3
    envs = make_vec(n, scenario=sc, vary=SOILS)
    assert envs.metadata["autoreset_mode"] is gymnasium.vector.AutoresetMode.NEXT_STEP
    assert envs.num_envs == n
    assert envs.observation_space.shape == (n, 12) and envs.action_space.shape == (n, 2)
    assert envs.single_observation_space == xg.DigEnv(sc).observation_space
    acts = actions(300, (n, 2))
    obs, rew = rollout(envs, acts, seed=11)
    assert obs.shape == (251, n, 12) and rew.shape == (250, n)
    assert all(o in envs.observation_space for o in obs)
    for i in range(n):
        single = xg.DigEnv(envs.unwrapped.batch.lane_scenario(i))
        o, r = rollout(single, acts[:, i])
        assert np.array_equal(o, obs[:, i]) and np.array_equal(r, rew[:, i]), f"lane {i}"
    # the soils differ, so the lanes do
    assert not np.array_equal(obs[:, 0], obs[:, 1])


def test_seeded_reset_reproduces_and_seeds_the_action_space(sc):
    env = xg.DigEnv(sc, vary=SOILS)
    acts = actions(40, (2,))
    o1, r1 = rollout(env, acts, seed=5)
    s1 = env.action_space.sample()
    o2, r2 = rollout(env, acts, seed=5)
    s2 = env.action_space.sample()
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(s1, s2)
    o3, r3 = rollout(env, acts, seed=6)
    assert not np.array_equal(o1, o3)
    # unseeded resets after a seeded one draw the same soil seeds again
    env.reset(seed=9)
    seeds_a = [env.reset()[1]["soil_seed"] for _ in range(3)]
    env.reset(seed=9)
    seeds_b = [env.reset()[1]["soil_seed"] for _ in range(3)]
    assert seeds_a == seeds_b and len(set(seeds_a)) == 3


@pytest.mark.parametrize("frame_skip", [10, 7])
def test_truncated_at_the_path_end(sc, frame_skip):
    env = xg.DigEnv(sc, frame_skip=frame_skip)
    env.reset(seed=0)
    n_steps = env.batch.n_steps[0]
    length, ended = 0, False
    while not ended:
        obs, r, term, trunc, info = env.step(np.zeros(2))
        length += 1
        assert not term
        ended = trunc
        assert length <= n_steps
    assert length == math.ceil(n_steps / frame_skip)
    assert obs[11] == 1.0 and info["t"] == pytest.approx(2.5)
    assert env.batch.status[0] == excav.Batch.DONE


def test_next_step_autoreset_per_lane(sc):
    # lane 0 digs for 1 s, lane 1 for 2 s (+ 0.5 s of hold each): 150 and 250 env steps
    vary = {"path.duration": np.array([1.0, 2.0]), "soil.k_x": excav.Uniform(1000, 1500)}
    envs = make_vec(2, scenario=sc, vary=vary)
    batch = envs.unwrapped.batch
    obs0, info0 = envs.reset(seed=3)
    k_x = [[batch.lane_scenario(i).get("soil.k_x")] for i in range(2)]
    a = np.full((2, 2), 0.002)
    for k in range(150):
        obs, r, term, trunc, info = envs.step(a)
    assert trunc.tolist() == [True, False] and not term.any()
    assert obs[0, 11] == 1.0 and envs.unwrapped.batch.metrics["t_end"][0] == pytest.approx(1.5)
    # the next step resets lane 0 only, ignoring its action
    other = make_vec(2, scenario=sc, vary=vary)
    other.reset(seed=3)
    for k in range(150):
        other.step(a)
    obs, r, term, trunc, info = envs.step(np.array([[0.05, -0.05], [0.002, 0.002]]))
    obs_b, r_b, *_ = other.step(np.array([[-0.05, 0.05], [0.002, 0.002]]))
    assert np.array_equal(obs[0], obs0[0]) and np.array_equal(obs, obs_b)
    assert r[0] == 0.0 and r[1] != 0.0 and not term.any() and not trunc.any()
    assert info["t"].tolist() == [0.0, pytest.approx(1.51)]
    assert info["soil_seed"][0] != 3 and info["soil_seed"][1] == 3
    k_x[0].append(batch.lane_scenario(0).get("soil.k_x"))  # a new soil: sample 0 of the new seed
    drawn = excav.Batch(sc, 2, vary=vary, seed=int(info["soil_seed"][0]))
    assert k_x[0][1] == drawn.lane_scenario(0).get("soil.k_x") != k_x[0][0]
    assert batch.lane_scenario(1).get("soil.k_x") == k_x[1][0]
    # lane 0 runs a new episode of 150 steps; lane 1 ends on its 250th
    for k in range(99):
        obs, r, term, trunc, info = envs.step(a)
    assert trunc.tolist() == [False, True]
    assert obs[0, 11] == pytest.approx(0.99 / 1.5)
    for k in range(51):
        obs, r, term, trunc, info = envs.step(a)
        assert trunc[0] == (k == 50)
    envs.step(a)  # and a third soil
    assert batch.lane_scenario(0).get("soil.k_x") not in k_x[0]


def test_autoreset_matches_gymnasiums_sync_vector_env(sc):
    # the same digs (no vary: the soil does not depend on the seeds) through
    # gymnasium's SyncVectorEnv of DigEnv, over the first autoreset
    kw = dict(scenario=sc, duration=1.0, hold=0.2)
    ours = make_vec(3, **kw)
    ref = gymnasium.make_vec(xg.ENV_ID, num_envs=3, vectorization_mode="sync", **kw)
    assert ref.metadata["autoreset_mode"] == ours.metadata["autoreset_mode"]
    acts = actions(130, (3, 2), bound=0.02)
    got = [ours.reset(seed=1)[0]]
    want = [ref.reset(seed=1)[0]]
    for a in acts:
        got.append(ours.step(a)[:4])
        want.append(ref.step(a)[:4])
    assert got[120][3].all() and not got[121][3].any()  # truncated at 120 steps, then reset
    for g, w in zip(got, want):
        for x, y in zip(g, w):
            assert np.array_equal(x, y)


def test_failure_terminates_with_the_error_and_the_penalty(sc):
    env = xg.DigEnv(sc, action="torque", torque_max=1e7, fail_penalty=2.0)
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.array([1e7, -1e7, 1e7]))
    assert term and not trunc
    assert "diverged" in info["error"] and env.batch.status[0] == excav.Batch.FAILED
    assert obs in env.observation_space
    assert r <= -2.0 * (250 - 1)


def test_autoreset_after_a_failure(sc):
    envs = make_vec(2, scenario=sc, action="torque", torque_max=1e7)
    envs.reset(seed=0)
    blow = np.array([[0.0, 0.0, 0.0], [1e7, -1e7, 1e7]])
    obs, r, term, trunc, info = envs.step(blow)
    assert term.tolist() == [False, True] and info["_error"].tolist() == [False, True]
    assert "diverged" in info["error"][1]
    obs, r, term, trunc, info = envs.step(np.zeros((2, 3)))
    assert envs.unwrapped.batch.status.tolist() == [excav.Batch.RUNNING] * 2
    assert obs[1, 11] == 0.0 and r[1] == 0.0 and "error" not in info


def test_torque_mode_runs_and_clips(sc):
    env = xg.DigEnv(sc, action="torque")
    assert np.array_equal(env.action_space.high, xg.DEFAULT_TORQUE_MAX)
    limited = xg.DigEnv(sc.with_({"arm.torque_limit": [300, 0, 50]}), action="torque")
    assert limited.action_space.high.tolist() == [300.0, 500.0, 50.0]
    env.reset(seed=0)
    env.step(np.array([1e4, -1e4, 20.0]))
    assert env.batch.tau[0].tolist() == [500.0, -500.0, 20.0]
    # a whole torque episode under a gravity-holding PD law in numpy
    kp, kd = np.array([1000.0, 1000.0, 300.0]), np.array([127.9, 83.8, 2.83])
    obs, _ = env.reset(seed=0)
    q0, steps, trunc = obs[:3].copy(), 0, False
    while not trunc:
        obs, r, term, trunc, _ = env.step(kp * (q0 - obs[:3]) - kd * obs[3:6])
        assert not term
        steps += 1
    assert steps == 250 and env.batch.metrics["status"] == ["ok"]


def test_accommodation_is_clipped_and_offsets_the_command(sc):
    env, ref = xg.DigEnv(sc), xg.DigEnv(sc)
    env.reset(seed=0)
    ref.reset(seed=0)
    o, *_ = env.step(np.array([1.0, -3.0]))
    o_ref, *_ = ref.step(np.array([0.1, -0.1]))
    assert np.array_equal(o, o_ref)
    b = env.batch
    assert np.allclose(b.tip_cmd[0], b.tip_des[0] - [0.1, -0.1], atol=1e-12)
    with pytest.raises(ValueError, match="action: expected shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="action: expected finite"):
        env.step(np.array([np.nan, 0.0]))


def test_reward_formula(sc):
    w = dict(w_depth=2.0, w_force=0.5, w_effort=3.0, depth_scale=0.02, force_scale=200.0)
    env = xg.DigEnv(sc, max_accommodation=0.05, **w)
    env.reset(seed=0)
    a = np.array([0.01, -0.02])
    for _ in range(30):
        obs, r, *_ = env.step(a)
    b = env.batch
    want = -(
        2.0 * (b.depth_err[0] / 0.02) ** 2
        + 0.5 * np.sum((b.force[0] / 200.0) ** 2)
        + 3.0 * np.sum((a / 0.05) ** 2)
    )
    assert r == pytest.approx(want, rel=1e-12) and r < -0.1
    assert obs[7] == pytest.approx(b.depth_err[0] / 0.02)
    assert np.allclose(obs[8:10], b.force_sensor[0] / 200.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"action": "force"}, "action: .*'force'"),
        ({"frame_skip": 0}, "frame_skip: .*0"),
        ({"frame_skip": 2.5}, "frame_skip: .*2.5"),
        ({"scenario": "paper-mov"}, "scenario: .*'paper-mov'"),
        ({"duration": -1}, "duration: .*-1"),
        ({"hold": float("nan")}, "hold: .*nan"),
        ({"w_force": -0.1}, "w_force: .*-0.1"),
        ({"depth_scale": 0}, "depth_scale: .*0"),
        ({"max_accommodation": "big"}, "max_accommodation: .*'big'"),
        ({"torque_max": 100.0}, "torque_max: only with action=\"torque\""),
        ({"action": "torque", "torque_max": [1, 2]}, r"torque_max: .*\[1, 2\]"),
        ({"vary": ["soil.k_z=uniform(1,2)"]}, "vary: .*soil.k_z"),
        ({"vary": {"soil.k_x": np.ones(5)}}, "vary.*5"),
        ({"threads": 0}, "threads: .*0"),
        ({"render_mode": "human"}, "render_mode: .*'human'"),
    ],
)
def test_bad_arguments_name_themselves(sc, kwargs, match):
    kw = {"scenario": sc, **kwargs}
    with pytest.raises(ValueError, match=match):
        xg.DigEnv(**kw)


def test_bad_vector_arguments(sc):
    with pytest.raises(ValueError, match="num_envs: .*0"):
        make_vec(0, scenario=sc)
    envs = make_vec(2, scenario=sc)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: expected shape \(2, 2\)"):
        envs.step(np.zeros(2))
    with pytest.raises(ValueError, match="options"):
        envs.reset(options={"lanes": [0]})


def test_vary_draws_soils_per_lane_and_reset_seed_redraws_them(sc):
    n = 4
    envs = make_vec(n, scenario=sc, vary=SOILS)
    batch = envs.unwrapped.batch
    ref = excav.Batch(sc, n, vary=SOILS, seed=21)

    def soils():
        return [batch.lane_scenario(i).get("soil.k_x") for i in range(n)]

    envs.reset(seed=21)
    first = soils()
    assert first == [ref.lane_scenario(i).get("soil.k_x") for i in range(n)]
    assert len(set(first)) == n
    a = np.zeros((n, 2))
    for _ in range(50):
        obs, *_ = envs.step(a)
    fx = obs[:, 8]
    assert len(set(fx.tolist())) == n  # the lanes feel different forces
    envs.reset(seed=22)
    assert all(x != y for x, y in zip(soils(), first))
    envs.reset(seed=21)
    assert soils() == first
    for _ in range(50):
        obs, *_ = envs.step(a)
    assert np.array_equal(obs[:, 8], fx)


def test_the_tuning_example_runs_small_and_its_builtin_row_is_the_sweeps(tmp_path):
    """examples/tune_compliance.py on a small search: the held-out table has
    the three policies, and the built-in row's p95 is what excav.sweep gives
    for the same held-out soils (an independent path to the same digs)."""
    import re
    import subprocess
    import sys
    from pathlib import Path

    ex = Path(__file__).resolve().parents[2] / "examples" / "tune_compliance.py"
    args = ["--iterations", "2", "--population", "4", "--soils", "2", "--eval-soils", "16",
            "--duration", "2", "--hold", "0.5", "--out", str(tmp_path / "f.png")]
    p = subprocess.run([sys.executable, str(ex), *args], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    rows = {m.group(1): float(m.group(2)) for m in re.finditer(
        r"^(Table 1, numpy policy|tuned, numpy policy|Table 1, built-in)\s+([0-9.]+)", p.stdout, re.M)}
    assert set(rows) == {"Table 1, numpy policy", "tuned, numpy policy", "Table 1, built-in"}, p.stdout
    seed = int(re.search(r"held-out soils \(seed (\d+)\)", p.stdout).group(1))
    sc = excav.Scenario.builtin("paper-moving").with_({"path.duration": 2, "path.hold": 0.5})
    res = excav.sweep(sc, samples=16, seed=seed, vary=excav.default_vary(), controllers=["compliance"])
    p95 = float(np.percentile(np.asarray(res["compliance.max_depth_err"]), 95)) * 1e3
    assert rows["Table 1, built-in"] == pytest.approx(p95, abs=1e-3)  # printed to 3 decimals, mm
