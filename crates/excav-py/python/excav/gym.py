"""Gymnasium environments of an excav dig: ``excav/Dig-v0``.

Importing this module registers ``excav/Dig-v0`` with gymnasium (the
``excav[gym]`` extra), so that

>>> import gymnasium, excav.gym
>>> env = gymnasium.make("excav/Dig-v0", frame_skip=10)
>>> envs = gymnasium.make_vec("excav/Dig-v0", num_envs=8, vectorization_mode="vector_entry_point")

give a :class:`DigEnv` (one dig) and a :class:`DigVectorEnv` (``num_envs``
digs stepped together on one ``excav.Batch``, in Rust, the GIL released).
Both run the same logic (``_DigCore``) on the batch's numpy arrays.

An episode is one dig of the scenario: the tip follows the trench path from
``t = 0`` to the end of the hold. Each env step advances ``frame_skip``
control periods (``sim.dt``, 1 ms in the built-in scenarios).

Actions (``action=``):

- ``"accommodation"`` (default): ``Box(-max_accommodation, max_accommodation,
  (2,), float64)``, m. The arm runs its PD controller (``controller="pd"``)
  on the commanded tip ``tip_des - a``: the action is the position
  accommodation (x_f, y_f) of a compliance controller. It takes effect from
  the next control command: the command of the env step's first control
  period was computed at the end of the previous period, so the action acts
  one period (1 ms) late.
- ``"torque"``: ``Box(-torque_max, torque_max, (3,), float64)``, N·m, the
  joint torques themselves (``controller="external"``), applied from the
  step's first control period. ``torque_max`` defaults to the scenario's
  ``arm.torque_limit``, and to ``DEFAULT_TORQUE_MAX`` for a joint the
  scenario leaves unlimited (0).

Actions outside the Box are clipped to it (and that is what the effort term
of the reward sees); non-finite actions raise ``ValueError``.

Observation: ``Box(OBS_LOW, OBS_HIGH, (12,), float64)``, each element clipped
to its bound (see ``OBSERVATION``):

====  =============  ====================================================
 0-2  q1..q3         joint angles, rad (±2π)
 3-5  qd1..qd3       joint rates, rad/s (±50)
 6    tip_err_x      (tip_x − tip_des_x) / depth_scale (±100)
 7    depth_err      (tip_y − tip_des_y) / depth_scale (±100)
 8-9  force_x/y      force sensor reading / force_scale (±100)
 10   in_soil        1.0 with the tip in soil, else 0.0
 11   progress       t / (n_steps · dt) of the dig, 0 to 1
====  =============  ====================================================

Reward, evaluated at the end of each env step, with ``a_max`` the Box bound:

    r = −( w_depth · (depth_err / depth_scale)²
         + w_force · |F / force_scale|²
         + w_effort · |a / a_max|² )

where F is the tip force on the soil (N) and the scaled depth error and
force are clipped as in the observation. A step that fails the dig also
gets ``− fail_penalty × (env steps it had left)``, so that ending a dig
early never pays.

Episode end: ``truncated`` when the dig reaches its end (``Batch.DONE``,
after ``ceil(n_steps / frame_skip)`` steps), ``terminated`` when it fails
(``Batch.FAILED``, e.g. diverged; ``info["error"]`` has the message).

Soils: ``vary`` randomises the scenario as ``excav.Batch`` / ``excav.sweep``
do. ``reset(seed=s)`` puts lane i on sample i of seed s (the same soil as
``excav.Batch(..., vary=vary, seed=s)`` lane i); an unseeded reset, and
every autoreset, draws a new soil seed from the env's ``np_random``.
``info["soil_seed"]`` tells which seed the lane's soil is a sample of.
"""

from __future__ import annotations

import math
import os
from typing import Any, Dict, Optional, Sequence, Tuple, Union

try:
    import gymnasium
    from gymnasium import spaces
    from gymnasium.vector import AutoresetMode, VectorEnv
    from gymnasium.vector.utils import batch_space
except ImportError as _e:  # pragma: no cover - depends on the environment
    raise ImportError(
        "excav.gym needs gymnasium: install the excav[gym] extra "
        "(pip install 'excav[gym]', or pip install 'gymnasium>=1.0' numpy)"
    ) from _e

import numpy as np

import excav

__all__ = [
    "DEFAULT_TORQUE_MAX",
    "ENV_ID",
    "OBSERVATION",
    "OBS_HIGH",
    "OBS_LOW",
    "DigEnv",
    "DigVectorEnv",
]

ENV_ID = "excav/Dig-v0"
"""The registered gymnasium id."""

DEFAULT_TORQUE_MAX = (500.0, 500.0, 100.0)
"""Torque bound, N·m, of the joints (shoulder, elbow, wrist) the scenario leaves unlimited."""

OBSERVATION = (
    ("q1", "rad"),
    ("q2", "rad"),
    ("q3", "rad"),
    ("qd1", "rad/s"),
    ("qd2", "rad/s"),
    ("qd3", "rad/s"),
    ("tip_err_x", "(tip_x - tip_des_x) / depth_scale"),
    ("depth_err", "(tip_y - tip_des_y) / depth_scale"),
    ("force_x", "force sensor x / force_scale"),
    ("force_y", "force sensor y / force_scale"),
    ("in_soil", "0 or 1"),
    ("progress", "t / (n_steps * dt)"),
)
"""The observation's elements: (name, unit)."""

_Q_MAX, _QD_MAX, _SCALED_MAX = 2 * math.pi, 50.0, 100.0
OBS_HIGH = np.array([_Q_MAX] * 3 + [_QD_MAX] * 3 + [_SCALED_MAX] * 4 + [1.0, 1.0])
"""Upper bounds of the observation."""
OBS_LOW = np.concatenate([-OBS_HIGH[:10], [0.0, 0.0]])
"""Lower bounds of the observation."""

_ACTIONS = ("accommodation", "torque")
_SEED_END = 2**63


def _number(name: str, value: Any, *, zero_ok: bool = False) -> float:
    """`value` as a finite float > 0 (>= 0 with `zero_ok`), else ValueError naming `name`."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not zero_ok):
        bound = ">= 0" if zero_ok else "> 0"
        raise ValueError(f"{name}: expected a finite number {bound}, got {value!r}")
    return v


def _integer(name: str, value: Any) -> int:
    """`value` as an int >= 1, else ValueError naming `name`."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
    return int(value)


def _scenario(scenario: Any) -> "excav.Scenario":
    """An excav.Scenario from a Scenario, a built-in name or a scenario file path."""
    if isinstance(scenario, excav.Scenario):
        return scenario.copy()
    if isinstance(scenario, (str, os.PathLike)):
        name = os.fspath(scenario)
        if name in excav.Scenario.builtins():
            return excav.Scenario.builtin(name)
        if os.path.isfile(name):
            return excav.Scenario.from_file(name)
    raise ValueError(
        "scenario: expected an excav.Scenario, a built-in name ("
        + ", ".join(excav.Scenario.builtins())
        + f") or a scenario file, got {scenario!r}"
    )


class _DigCore:
    """The environment logic on an ``excav.Batch`` of n lanes, in numpy:
    spaces, actions, observation, reward and episode ends. DigEnv (n = 1)
    and DigVectorEnv (n = num_envs) are thin gymnasium faces of it."""

    def __init__(
        self,
        n: int,
        scenario: Any = "paper-moving",
        *,
        action: str = "accommodation",
        frame_skip: int = 10,
        vary: Any = None,
        duration: Optional[float] = None,
        hold: Optional[float] = None,
        max_accommodation: float = 0.1,
        torque_max: Union[None, float, Sequence[float]] = None,
        w_depth: float = 1.0,
        w_force: float = 0.1,
        w_effort: float = 0.01,
        depth_scale: float = 0.01,
        force_scale: float = 1000.0,
        fail_penalty: float = 10.0,
        threads: Optional[int] = None,
    ) -> None:
        if action not in _ACTIONS:
            raise ValueError(f"action: expected one of {' | '.join(_ACTIONS)}, got {action!r}")
        self.torque = action == "torque"
        self.frame_skip = _integer("frame_skip", frame_skip)
        sc = _scenario(scenario)
        if duration is not None:
            sc = sc.with_({"path.duration": _number("duration", duration)})
        if hold is not None:
            sc = sc.with_({"path.hold": _number("hold", hold, zero_ok=True)})
        self.w = np.array(
            [_number(k, v, zero_ok=True) for k, v in
             (("w_depth", w_depth), ("w_force", w_force), ("w_effort", w_effort))]
        )
        self.depth_scale = _number("depth_scale", depth_scale)
        self.force_scale = _number("force_scale", force_scale)
        self.fail_penalty = _number("fail_penalty", fail_penalty, zero_ok=True)
        if threads is not None:
            _integer("threads", threads)

        if self.torque:
            if torque_max is None:
                limit = np.asarray(sc.get("arm.torque_limit"), dtype=np.float64)
                high = np.where(limit > 0, limit, DEFAULT_TORQUE_MAX)
            else:
                t = np.asarray(torque_max, dtype=object)
                if t.ndim > 1 or t.size not in (1, 3):
                    raise ValueError(
                        f"torque_max: expected a number or 3 numbers (N·m), got {torque_max!r}"
                    )
                values = np.broadcast_to(t.ravel(), (3,))
                high = np.array([_number("torque_max", v) for v in values])
        else:
            if torque_max is not None:
                raise ValueError('torque_max: only with action="torque", got ' f"{torque_max!r}")
            high = np.full(2, _number("max_accommodation", max_accommodation))
        self.a_max = high
        self.dim = len(high)
        self.single_action_space = spaces.Box(-high, high, dtype=np.float64)
        self.single_observation_space = spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float64)

        try:
            self.batch = excav.Batch(
                sc, n, vary=vary, seed=0,
                controller="external" if self.torque else "pd", threads=threads,
            )
        except excav.ParameterError as e:  # the only argument left unchecked is vary
            if "vary" in str(e):
                raise
            raise excav.ParameterError(f"vary: {e}") from None
        self.n = n
        self.env_steps = -(-np.array(self.batch.n_steps) // self.frame_skip)
        self.horizon = np.array(self.batch.n_steps) * np.array(self.batch.dt)
        self.elapsed = np.zeros(n, dtype=np.int64)
        self.soil_seed = np.zeros(n, dtype=np.int64)

    def action(self, action: Any, shape: Tuple[int, ...]) -> np.ndarray:
        """`action` of `shape` as a float64 (n, dim) array clipped to the Box."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"action: expected shape {shape}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action: expected finite numbers, got {action!r}")
        clipped: np.ndarray = np.minimum(np.maximum(a, -self.a_max), self.a_max)
        return clipped.reshape(self.n, self.dim)

    def reset(self, seed: int, lanes: Optional[np.ndarray] = None) -> None:
        """Puts `lanes` (None: all) back at step 0, their soils sample i of `seed`."""
        self.batch.reset(seed=seed, lanes=None if lanes is None else lanes.tolist())
        sel = slice(None) if lanes is None else lanes
        self.elapsed[sel] = 0
        self.soil_seed[sel] = seed

    def observe(self) -> np.ndarray:
        """A new (n, 12) observation of every lane (see OBSERVATION)."""
        b = self.batch
        obs = np.empty((self.n, len(OBSERVATION)))
        obs[:, 0:3] = b.q
        obs[:, 3:6] = b.qd
        obs[:, 6] = (b.tip[:, 0] - b.tip_des[:, 0]) / self.depth_scale
        obs[:, 7] = b.depth_err / self.depth_scale
        obs[:, 8:10] = b.force_sensor / self.force_scale
        obs[:, 10] = b.in_soil
        obs[:, 11] = b.t / self.horizon
        return _clip(obs, OBS_LOW, OBS_HIGH)

    def step(self, a: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advances the running lanes `frame_skip` periods under action `a`
        ((n, dim), clipped); returns (reward, terminated, truncated), (n,) each."""
        b = self.batch
        self.elapsed += b.status == excav.Batch.RUNNING
        if self.torque:
            b.step(self.frame_skip, tau=a)
        else:
            b.step(self.frame_skip, accommodation=a)
        terminated = b.status == excav.Batch.FAILED
        truncated = b.status == excav.Batch.DONE
        depth = _clip(b.depth_err / self.depth_scale, -_SCALED_MAX, _SCALED_MAX)
        force = _clip(b.force / self.force_scale, -_SCALED_MAX, _SCALED_MAX)
        effort = a / self.a_max
        reward = -(
            self.w[0] * depth * depth
            + self.w[1] * (force * force).sum(axis=1)
            + self.w[2] * (effort * effort).sum(axis=1)
        )
        if terminated.any():
            reward -= terminated * (self.fail_penalty * (self.env_steps - self.elapsed))
        return reward, terminated, truncated

    def info(self, terminated: np.ndarray) -> Dict[str, np.ndarray]:
        """Per-lane info arrays: t [s], depth_err [m], soil_seed, and error
        (the failure's text, None elsewhere) when a lane terminated."""
        info: Dict[str, np.ndarray] = {
            "t": self.batch.t.copy(),
            "depth_err": self.batch.depth_err.copy(),
            "soil_seed": self.soil_seed.copy(),
        }
        if terminated.any():
            errors = self.batch.errors
            info["error"] = np.array(
                [errors[i] if terminated[i] else None for i in range(self.n)], dtype=object
            )
        return info


_KWARGS_DOC = """
    - ``scenario``: an ``excav.Scenario``, a built-in name or a scenario file
      (default ``"paper-moving"``).
    - ``action``: ``"accommodation"`` (tip offset, m, on the PD controller) or
      ``"torque"`` (joint torques, N·m).
    - ``frame_skip``: control periods per env step (default 10: 10 ms).
    - ``vary``: domain randomisation as in ``excav.Batch``: None (the
      scenario's soil), ``{key: distribution}``, ``["KEY=DIST", ...]`` or
      ``{key: array}`` (one value per lane); ``excav.default_vary()`` is the
      CLI's ×U(0.7, 1.3) on every soil coefficient.
    - ``duration``, ``hold``: override ``path.duration`` and ``path.hold``, s.
    - ``max_accommodation``: action bound of ``"accommodation"``, m (0.1).
    - ``torque_max``: action bound of ``"torque"``, N·m (a number or 3).
    - ``w_depth``, ``w_force``, ``w_effort``: reward weights (1, 0.1, 0.01).
    - ``depth_scale`` (m, 0.01) and ``force_scale`` (N, 1000): the scales of
      the reward's and the observation's depth error and force.
    - ``fail_penalty``: reward per env step left when the dig fails (10).
    - ``threads``: threads stepping the batch (None: every core; at
      frame_skip 1, 1 is faster: waking the others costs more than they do).
"""


class DigEnv(gymnasium.Env):
    __doc__ = """One excav dig as a gymnasium environment (``excav/Dig-v0``); see the
    module's doc for the spaces, the reward and the episode ends.
    """ + _KWARGS_DOC

    metadata: Dict[str, Any] = {"render_modes": []}

    def __init__(self, scenario: Any = "paper-moving", *, render_mode: Optional[str] = None,
                 **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode: DigEnv renders nothing, got {render_mode!r}")
        self._core = _DigCore(1, scenario, **kwargs)
        self.observation_space = self._core.single_observation_space
        self.action_space = self._core.single_action_space

    @property
    def batch(self) -> "excav.Batch":
        """The ``excav.Batch`` of one lane the env steps (metrics, lane_scenario, arrays)."""
        return self._core.batch

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Starts a dig: with `seed`, on soil sample 0 of `seed` (and the
        action space seeded with it), else on a soil seed drawn from
        ``np_random``. `options` must be None or empty."""
        super().reset(seed=seed)
        _no_options(options)
        if seed is not None:
            self.action_space.seed(seed)
        self._core.reset(seed if seed is not None else _draw(self.np_random))
        return self._core.observe()[0], _scalars(self._core.info(np.zeros(1, bool)))

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Advances the dig `frame_skip` control periods under `action`."""
        a = self._core.action(action, (self._core.dim,))
        reward, terminated, truncated = self._core.step(a)
        info = _scalars(self._core.info(terminated))
        obs = self._core.observe()[0]
        return obs, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info


class DigVectorEnv(VectorEnv):
    __doc__ = """``num_envs`` excav digs stepped together on one ``excav.Batch``, a
    native gymnasium VectorEnv with next-step autoreset: the step after a
    lane's episode ends resets that lane (on a new soil seed drawn from
    ``np_random``), ignores its action and returns its first observation
    with reward 0 and neither terminated nor truncated. Lane i behaves as a
    ``DigEnv`` of ``batch.lane_scenario(i)`` given the same actions.

    - ``num_envs``: lanes (>= 1).
    """ + _KWARGS_DOC

    metadata: Dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, scenario: Any = "paper-moving", *,
                 render_mode: Optional[str] = None, **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode: DigVectorEnv renders nothing, got {render_mode!r}")
        self.num_envs = _integer("num_envs", num_envs)
        self._core = _DigCore(self.num_envs, scenario, **kwargs)
        self.single_observation_space = self._core.single_observation_space
        self.single_action_space = self._core.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    @property
    def batch(self) -> "excav.Batch":
        """The ``excav.Batch`` the env steps: lane i is sub-environment i.
        An ended lane's ``metrics`` stay until the next ``step`` resets it."""
        return self._core.batch

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Starts every lane's dig: with `seed`, lane i on soil sample i of
        `seed` (action spaces seeded with it), else on a seed drawn from
        ``np_random``. `options` must be None or empty."""
        super().reset(seed=seed)
        _no_options(options)
        if seed is not None:
            self.action_space.seed(seed)
            self.single_action_space.seed(seed)
        self._core.reset(seed if seed is not None else _draw(self.np_random))
        self._autoreset[:] = False
        return self._core.observe(), _masked(self._core.info(self._autoreset))

    def step(
        self, actions: Any
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        """Advances every lane `frame_skip` control periods under its row of
        `actions` ((num_envs, dim)); lanes whose episode ended on the
        previous step are reset instead."""
        a = self._core.action(actions, (self.num_envs, self._core.dim))
        reward, terminated, truncated = self._core.step(a)  # ended lanes do not move
        ended = self._autoreset
        if ended.any():
            self._core.reset(_draw(self.np_random), np.flatnonzero(ended))
            reward[ended] = 0.0
            terminated[ended] = truncated[ended] = False
        self._autoreset = terminated | truncated
        info = _masked(self._core.info(terminated))
        return self._core.observe(), reward, terminated, truncated, info


def _clip(x: np.ndarray, low: Any, high: Any) -> np.ndarray:
    """`x` clipped to [low, high] in place, NaN as 0."""
    np.minimum(np.maximum(x, low, out=x), high, out=x)
    nan = np.isnan(x)
    if nan.any():
        x[nan] = 0.0
    return x


def _no_options(options: Optional[Dict[str, Any]]) -> None:
    if options:
        raise ValueError(f"options: the excav envs take no reset options, got {options!r}")


def _draw(rng: np.random.Generator) -> int:
    """A soil seed from the env's generator."""
    return int(rng.integers(0, _SEED_END, dtype=np.int64))


def _scalars(info: Dict[str, np.ndarray]) -> Dict[str, Any]:
    """Lane 0 of per-lane info arrays, as Python scalars."""
    return {k: v[0].item() if v.dtype != object else v[0] for k, v in info.items()}


def _masked(info: Dict[str, np.ndarray]) -> Dict[str, Any]:
    """Per-lane info arrays with gymnasium's ``_key`` masks."""
    out: Dict[str, Any] = {}
    for k, v in info.items():
        out[k] = v
        out["_" + k] = np.array([x is not None for x in v]) if v.dtype == object \
            else np.ones(len(v), dtype=bool)
    return out


if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="excav.gym:DigEnv",
        vector_entry_point="excav.gym:DigVectorEnv",
    )
