"""Gymnasium environments of a planar N-joint arm reaching a target (thesis Sec. 4.2, Table 9.1).

``PlanarArmEnv`` is one arm; ``PlanarArmVectorEnv`` steps a batch of arms at once in numpy;
``SeededArms`` steps a batch of arms each drawing its targets from its own generator (what population
training steps). All three share the module-level helpers below (argument validation, action
application, reward, observation), so they cannot drift apart.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, TypeVar, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ikrl.kinematics import forward_kinematics, inner_reach, joint_positions, reach, segment_lengths, wrap_to_2pi
from ikrl.targets import TARGET_DISTRIBUTIONS, sample_targets
from ikrl.validation import require_bool, require_choice, require_int, require_real

if TYPE_CHECKING:
    import torch

ACTION_MODES = ("strategic", "one_shot")
TASK_TYPES = ("ReachGoalTask",)

# Observation layout: (target x, y, end effector x, y, q_0 .. q_{N-1}).
OBS_TARGET = slice(0, 2)
OBS_END_EFFECTOR = slice(2, 4)
OBS_ANGLES = slice(4, None)

ArrayT = TypeVar("ArrayT", np.ndarray, "torch.Tensor")  # angles_after

# float32(2*pi) lies above 2*pi, so it bounds every float32-rounded angle in [0, 2*pi).
_TWO_PI_F32 = np.float32(2.0 * math.pi)
# Relative slack for user-given targets on the reach boundary (well below a float32 ulp).
_REACH_TOLERANCE = 1e-9
_RESET_OPTIONS = frozenset({"target", "angles"})
# Initial angles (reset options) are wrapped to [0, 2*pi), but only where the wrap is exact enough to mean the
# angle given: float64 spacing is 1.2e-10 rad at 1e6 and exceeds 2*pi beyond 3.6e16, where 1e300 wraps to an
# arbitrary angle. Nothing larger than a few turns is a pose anyone means.
MAX_ABS_ANGLE = 1e6


@dataclass(frozen=True)
class EnvRules:
    """The task's rules that a workflow config (key ``env``) and the commands' environment flags set (Table 9.1):
    the one list of their names, defaults and bounds.

    ``ikrl.cli`` builds its flags from it (``--segment-length`` ... ``--no-normalize``), the workflow's rules
    pass a config's ``env`` as those flags (:func:`env_flags`), and :func:`validate_env_args` takes its
    defaults and checks from it; ``tests/test_env.py`` checks that the config schema's ``env`` states the same
    keys, defaults and bounds. A bool rule's flag turns its default around (``--no-normalize``).
    """

    segment_length: float = field(default=1.0, metadata={"greater_than": 0, "help": "length of each segment"})
    n_time_steps: int = field(default=400, metadata={"at_least": 1, "help": "episode length (truncation horizon)"})
    epsilon: float = field(default=0.1, metadata={"greater_than": 0, "help": "success radius"})
    bonus: float = field(default=0.0, metadata={"help": "reward added on success"})
    normalize: bool = field(default=True, metadata={"help": "reward divided by N"})

    def __post_init__(self) -> None:
        for rule in fields(self):
            check_rule(rule.name, getattr(self, rule.name))


def check_rule(name: str, value: Any) -> int | float | bool:
    """``value`` as the type of :class:`EnvRules`'s ``name``, within its bounds; ValueError naming it if not."""
    rule = next(rule for rule in fields(EnvRules) if rule.name == name)
    if isinstance(rule.default, bool):
        return require_bool(name, value)
    if isinstance(rule.default, int):
        return require_int(name, value, rule.metadata.get("at_least"))
    return require_real(name, value, greater_than=rule.metadata.get("greater_than"))


def env_flags(rules: Mapping[str, Any]) -> str:
    """The command-line flags that set ``rules`` (a config's ``env``: every rule of :class:`EnvRules`), each
    value written as given: ``--segment-length 1.0 --n-time-steps 400 --epsilon 0.1 --bonus 0.0``, and
    ``--no-normalize`` where ``normalize`` is false."""
    flags = []
    for rule in fields(EnvRules):
        name, value = rule.name.replace("_", "-"), rules[rule.name]
        if isinstance(rule.default, bool):
            if bool(value) != rule.default:
                flags.append(f"--no-{name}" if rule.default else f"--{name}")
        else:
            flags.append(f"--{name} {value}")
    return " ".join(flags)


@dataclass(frozen=True, eq=False)
class PlanarArmConfig:
    """Validated task parameters shared by the single and the vector environment."""

    n_joints: int
    lengths: np.ndarray
    n_time_steps: int
    action_mode: str
    rescale_actions: bool
    action_min: float
    action_max: float
    task_type: str
    epsilon: float
    bonus: float
    normalize: bool
    order: int
    target_distribution: str
    reach: float
    min_reach: float
    action_low: np.ndarray
    action_high: np.ndarray

    def action_space(self) -> spaces.Box:
        return spaces.Box(self.action_low, self.action_high, dtype=np.float32)

    def observation_space(self) -> spaces.Box:
        # One float32 ulp above the reach absorbs rounding of positions on the boundary.
        position = np.nextafter(np.float32(self.reach), np.float32(np.inf))
        low = np.concatenate((np.full(4, -position), np.zeros(self.n_joints))).astype(np.float32)
        high = np.concatenate((np.full(4, position), np.full(self.n_joints, _TWO_PI_F32))).astype(np.float32)
        return spaces.Box(low, high, dtype=np.float32)


def validate_env_args(
    n_joints: int,
    segment_length: float | np.ndarray | list[float] = EnvRules.segment_length,
    n_time_steps: int = EnvRules.n_time_steps,
    action_mode: str = "strategic",
    discrete_mode: bool = False,
    rescale_actions: bool = False,
    action_min: float = -1.0,
    action_max: float = 1.0,
    task_type: str = "ReachGoalTask",
    epsilon: float = EnvRules.epsilon,
    bonus: float = EnvRules.bonus,
    normalize: bool = EnvRules.normalize,
    order: int = 2,
    target_distribution: str = "thesis",
) -> PlanarArmConfig:
    """Check the environment's constructor arguments (Table 9.1 keys) and derive the config.

    Raises ValueError naming the offending argument.
    """
    n_joints = require_int("n_joints", n_joints, 1)
    try:
        kind = np.asarray(segment_length).dtype.kind
    except (ValueError, TypeError):  # a ragged sequence
        kind = "O"
    try:
        if kind not in "iuf":  # as n_joints: a number, never a string ("1") or a bool, nor a sequence of them
            raise TypeError(f"segment_length has dtype kind {kind!r}")
        lengths = segment_lengths(n_joints, segment_length)
    except (ValueError, TypeError) as error:
        raise ValueError(
            f"segment_length must be a positive number or {n_joints} positive numbers, got {segment_length!r}"
        ) from error
    n_time_steps = cast(int, check_rule("n_time_steps", n_time_steps))
    require_choice("action_mode", action_mode, ACTION_MODES)
    if require_bool("discrete_mode", discrete_mode):
        raise ValueError("discrete_mode=True is not supported: the arm only has continuous actions")
    rescale_actions = require_bool("rescale_actions", rescale_actions)
    action_min = require_real("action_min", action_min)
    action_max = require_real("action_max", action_max)
    if action_min >= action_max:
        raise ValueError(f"action_min must be < action_max, got {action_min} >= {action_max}")
    require_choice("task_type", task_type, TASK_TYPES)
    epsilon = check_rule("epsilon", epsilon)
    require_choice("target_distribution", target_distribution, TARGET_DISTRIBUTIONS)

    # The policy acts in the action space; rescaling maps its [-1, 1] onto [action_min, action_max].
    if rescale_actions:
        bounds = (-1.0, 1.0)
    elif action_mode == "strategic":
        bounds = (action_min, action_max)
    else:
        bounds = (-math.pi, math.pi)
    return PlanarArmConfig(
        n_joints=n_joints,
        lengths=lengths,
        n_time_steps=n_time_steps,
        action_mode=action_mode,
        rescale_actions=rescale_actions,
        action_min=action_min,
        action_max=action_max,
        task_type=task_type,
        epsilon=epsilon,
        bonus=check_rule("bonus", bonus),
        normalize=cast(bool, check_rule("normalize", normalize)),
        order=require_int("order", order, 1),
        target_distribution=target_distribution,
        reach=reach(lengths),
        min_reach=inner_reach(lengths),
        action_low=np.full(n_joints, bounds[0], dtype=np.float32),
        action_high=np.full(n_joints, bounds[1], dtype=np.float32),
    )


def as_finite_array(value: Any, name: str, shapes: tuple[tuple[int, ...], ...], limit: float = math.inf) -> np.ndarray:
    """``value`` as a float64 array of one of ``shapes``; ValueError if non-numeric, misshaped, non-finite or
    (``limit``) of an entry beyond ``+-limit``."""
    try:
        array = np.asarray(value)
    except (ValueError, TypeError) as error:  # ragged nested sequences
        raise ValueError(f"{name} must be a numeric array, got {type(value).__name__}") from error
    if array.dtype.kind not in "iuf":  # signed, unsigned, float: no bool, complex, str or object
        raise ValueError(f"{name} must have a real numeric dtype, got dtype {array.dtype}")
    if array.shape not in shapes:
        expected = " or ".join(str(shape) for shape in shapes)
        raise ValueError(f"{name} must have shape {expected}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {np.count_nonzero(~np.isfinite(array))} NaN/inf entries")
    if np.any(np.abs(array) > limit):
        worst = array.flat[int(np.argmax(np.abs(array)))]
        raise ValueError(f"{name} must lie within +-{limit:g}, got {float(worst)!r}")
    return array.astype(np.float64)


def validate_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """The action as a float64 array of ``shape``; ValueError for NaN/inf, wrong shape or non-numeric dtype."""
    return as_finite_array(action, "action", (shape,))


def check_reachable(targets: np.ndarray, config: PlanarArmConfig) -> None:
    """Raise ValueError if any target of shape (..., 2) lies outside the reachable annulus."""
    radius = np.hypot(targets[..., 0], targets[..., 1])
    slack = _REACH_TOLERANCE * config.reach
    if np.any(radius > config.reach + slack) or np.any(radius < config.min_reach - slack):
        raise ValueError(
            f"target outside the reachable annulus {config.min_reach:g} <= |p| <= {config.reach:g}: "
            f"|p| ranges over [{radius.min():g}, {radius.max():g}]"
        )


def sample_reachable_targets(
    rng: np.random.Generator, size: int | tuple[int, ...], config: PlanarArmConfig
) -> np.ndarray:
    """Targets of shape (*size, 2) from the configured distribution over the reachable annulus."""
    return sample_targets(rng, size, config.reach, config.target_distribution, config.min_reach)


def apply_action(q: np.ndarray, action: np.ndarray, config: PlanarArmConfig) -> np.ndarray:
    """Joint angles after ``action`` (both (..., N)), wrapped to [0, 2*pi)."""
    return wrap_to_2pi(angles_after(q, action, config))


def angles_after(q: ArrayT, action: ArrayT, arm: Any) -> ArrayT:
    """Joint angles after ``action`` (both (..., N)), not wrapped: numpy arrays or torch tensors alike.

    The action is clipped to [arm.action_low, arm.action_high] first, then rescaled to [action_min, action_max]
    if ``arm.rescale_actions``; "strategic" adds it to ``q``, "one_shot" takes it as the new angles. ``arm`` is a
    ``PlanarArmConfig`` or anything with those six attributes (the kinematic critic's features apply this map to
    tensors, ``ikrl.sac.critic_features``), so the environment and the critic map an action the same way.
    """
    applied = action.clip(arm.action_low, arm.action_high)
    if arm.rescale_actions:
        applied = arm.action_min + (applied + 1.0) * (0.5 * (arm.action_max - arm.action_min))
    return q + applied if arm.action_mode == "strategic" else applied


def end_effector_and_distance(q: np.ndarray, target: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End effector (..., 2) of angles ``q`` (..., N) and its Euclidean distance (...) to ``target`` (..., 2)."""
    ee = forward_kinematics(q, lengths)
    return ee, np.hypot(ee[..., 0] - target[..., 0], ee[..., 1] - target[..., 1])


def compute_reward(distance: np.ndarray | float, config: PlanarArmConfig) -> tuple[np.ndarray, np.ndarray]:
    """Reward of eq. 4.2 and success flag for the distance after the action.

    R = -distance / N when ``normalize`` (the thesis text's 1/N), else -distance; plus ``bonus``
    on success (distance <= epsilon).
    """
    distance = np.asarray(distance)
    success = distance <= config.epsilon
    scale = config.n_joints if config.normalize else 1
    return -distance / scale + config.bonus * success, success


def arm_transition(
    q: np.ndarray, action: np.ndarray, target: np.ndarray, config: PlanarArmConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One step of arm(s) at angles ``q`` (..., N) towards ``target`` (..., 2): the new angles, end effector,
    distance, reward and success (the step of ``PlanarArmEnv`` and ``SeededArms``)."""
    q = apply_action(q, action, config)
    ee, distance = end_effector_and_distance(q, target, config.lengths)
    reward, success = compute_reward(distance, config)
    return q, ee, distance, reward, success


def make_observation(target: np.ndarray, ee: np.ndarray, q: np.ndarray) -> np.ndarray:
    """float32 observation(s) (..., 4+N) = (target, end effector, q)."""
    obs = np.concatenate((target, ee, q), axis=-1).astype(np.float32)
    angles = obs[..., OBS_ANGLES]
    # An angle just below 2*pi rounds to float32(2*pi); it is the same angle as 0.
    angles[angles >= _TWO_PI_F32] = 0.0
    return obs


class _ArmRenderer:
    """Matplotlib drawing of one arm, reusing one figure and its artists across frames.

    "rgb_array" draws on a bare Agg canvas (no pyplot, no display needed). "human" uses a
    pyplot figure; with a non-interactive backend (headless) it draws without showing.
    """

    def __init__(self, lengths: np.ndarray, epsilon: float, human: bool, fps: int, size_px: int = 400) -> None:
        dpi = 100
        figsize = (size_px / dpi, size_px / dpi)
        self._human = human
        self._lengths = lengths
        self._pause = 1.0 / fps
        if human:
            import matplotlib.pyplot as plt

            self._fig = plt.figure(figsize=figsize, dpi=dpi)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._fig = Figure(figsize=figsize, dpi=dpi)
            FigureCanvasAgg(self._fig)
        from matplotlib.patches import Circle

        radius, inner = reach(lengths), inner_reach(lengths)
        ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_xlim(-1.1 * radius, 1.1 * radius)
        ax.set_ylim(-1.1 * radius, 1.1 * radius)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.add_patch(Circle((0.0, 0.0), radius, fill=False, linestyle="--", color="0.6"))
        if inner > 0:
            ax.add_patch(Circle((0.0, 0.0), inner, fill=False, linestyle="--", color="0.6"))
        self._goal = Circle((0.0, 0.0), epsilon, color="tab:red", alpha=0.3)
        ax.add_patch(self._goal)
        (self._target,) = ax.plot([], [], "x", color="tab:red", markersize=10, markeredgewidth=2)
        (self._arm,) = ax.plot([], [], "-o", color="tab:blue", linewidth=3, markersize=5, markerfacecolor="k")
        (self._ee,) = ax.plot([], [], "o", color="tab:orange", markersize=8)
        ax.plot([0.0], [0.0], "s", color="k", markersize=8)
        self._text = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", family="monospace")

    def draw(self, q: np.ndarray, target: np.ndarray, caption: str) -> np.ndarray | None:
        points = joint_positions(q, self._lengths)
        self._arm.set_data(points[:, 0], points[:, 1])
        self._ee.set_data(points[-1:, 0], points[-1:, 1])
        self._target.set_data(target[:1], target[1:])
        self._goal.set_center((float(target[0]), float(target[1])))
        self._text.set_text(caption)
        canvas = self._fig.canvas
        if not self._human:
            canvas.draw()
            # an Agg canvas (not human mode); matplotlib types the figure's canvas as the base class, which lacks it
            return np.asarray(canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]
        if canvas.required_interactive_framework is None:
            canvas.draw()  # headless: nothing to show, and plt.pause would warn
        else:
            import matplotlib.pyplot as plt

            canvas.draw_idle()
            plt.pause(self._pause)
        return None

    def close(self) -> None:
        if self._human:
            import matplotlib.pyplot as plt

            plt.close(self._fig)


class PlanarArmEnv(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    A planar robot arm of N joints and N segments, its base fixed at the origin, must bring its
    end effector to a target point (thesis Sec. 4.2). Joint angles are **absolute**: `q_i` is the
    heading of segment `i` against the +x axis, so the end effector is
    `ee = sum_i l_i (cos q_i, sin q_i)`.

    ## Action Space

    A `ndarray` of shape `(N,)`, float32.

    - `action_mode="strategic"` (thesis default): `q_{t+1} = (q_t + a) mod 2 pi`, a joint-angle
      increment in radians. Bounds `[action_min, action_max]` = `[-1, 1]` per joint by default.
    - `action_mode="one_shot"`: `q_{t+1} = a mod 2 pi`, the new angles. Bounds `[-pi, pi]`
      (Gymnasium's checker recommends a normalized space; use `rescale_actions=True` with
      `action_min=-pi, action_max=pi` to get one).
    - `rescale_actions=True`: the action space is `[-1, 1]` and the action is mapped linearly onto
      `[action_min, action_max]` before it is applied.

    Finite actions outside the action space are clipped to it. An action containing NaN or inf,
    of the wrong shape or of a non-numeric dtype raises `ValueError` and leaves the state unchanged.

    ## Observation Space

    A float32 `ndarray` of shape `(4 + N,)`; `R` is the reach, the sum of the segment lengths.

    | Num     | Observation              | Min | Max    |
    |---------|--------------------------|-----|--------|
    | 0, 1    | target x, y              | -R  | R      |
    | 2, 3    | end effector x, y        | -R  | R      |
    | 4..3+N  | joint angles q, wrapped  | 0   | 2 pi   |

    Angles lie in `[0, 2 pi)`; the position bounds sit one float32 ulp beyond `R` to absorb rounding.

    ## Rewards

    Eq. 4.2, computed after the action: `r = -||FK(q_{t+1}) - target|| / N` (`normalize=True`,
    the thesis text's 1/N) or `-||FK(q_{t+1}) - target||` (`normalize=False`), plus `bonus` on the
    step that succeeds.

    ## Starting State

    All angles 0, so the end effector starts at `(R, 0)` (`(N, 0)` for unit segments). The target
    is drawn from the reachable annulus `max(0, 2 max l - R) <= |p| <= R`: with
    `target_distribution="thesis"` (eq. 4.4) angle ~ U[0, 2 pi) and radius uniform (denser near
    the centre); with `"area_uniform"` uniformly over the area. For N = 1 only the circle `|p| = l`
    is reachable and targets lie on it. `reset(options=...)` may fix `"target"` (x, y), which must
    be reachable, and/or `"angles"` q of shape `(N,)`, wrapped to `[0, 2 pi)`; an angle beyond `+-1e6` rad
    (`MAX_ABS_ANGLE`, where the wrap loses its precision) raises `ValueError`.

    ## Episode End

    `terminated` is True when the distance after the action is `<= epsilon` (success).
    `truncated` is True from step `n_time_steps` on. Both are reported truthfully, so a success on
    step `n_time_steps` has both set. `info` is `{"distance": float, "success": bool}` on reset and
    step; `success` is `distance <= epsilon`.

    ## Arguments

    - `n_joints` (int, required): number of joints N.
    - `segment_length` (float or N floats, default 1.0; numbers, not strings).
    - `n_time_steps` (int, default 400): truncation horizon.
    - `action_mode` ("strategic" | "one_shot", default "strategic").
    - `discrete_mode` (default False; True is not supported).
    - `rescale_actions` (default False), `action_min` (default -1.0), `action_max` (default 1.0).
    - `task_type` (default "ReachGoalTask", the only task).
    - `epsilon` (default 0.1): success radius.
    - `bonus` (default 0.0): reward added on success.
    - `normalize` (default True): divide the distance by N.
    - `order` (default 2): kept for the Table 9.1 interface; only imitation tasks use it.
    - `target_distribution` ("thesis" | "area_uniform", default "thesis").
    - `render_mode` (None | "human" | "rgb_array").

    ```python
    >>> import gymnasium as gym, ikrl
    >>> env = gym.make("ikrl/PlanarArm-v0", n_joints=2)
    >>> obs, info = env.reset(seed=0, options={"target": (0.0, 1.0)})
    >>> obs
    array([0., 1., 2., 0., 0., 0.], dtype=float32)

    ```

    ## Version History

    * v0: Initial version.
    """

    # gymnasium.Env declares metadata an instance attribute with a class default (no ClassVar)
    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}  # noqa: RUF012

    def __init__(
        self,
        n_joints: int,
        segment_length: float | np.ndarray | list[float] = EnvRules.segment_length,
        n_time_steps: int = EnvRules.n_time_steps,
        action_mode: str = "strategic",
        discrete_mode: bool = False,
        rescale_actions: bool = False,
        action_min: float = -1.0,
        action_max: float = 1.0,
        task_type: str = "ReachGoalTask",
        epsilon: float = EnvRules.epsilon,
        bonus: float = EnvRules.bonus,
        normalize: bool = EnvRules.normalize,
        order: int = 2,
        target_distribution: str = "thesis",
        render_mode: str | None = None,
    ) -> None:
        self.config = validate_env_args(
            n_joints,
            segment_length=segment_length,
            n_time_steps=n_time_steps,
            action_mode=action_mode,
            discrete_mode=discrete_mode,
            rescale_actions=rescale_actions,
            action_min=action_min,
            action_max=action_max,
            task_type=task_type,
            epsilon=epsilon,
            bonus=bonus,
            normalize=normalize,
            order=order,
            target_distribution=target_distribution,
        )
        require_choice("render_mode", render_mode, (None, *self.metadata["render_modes"]))
        self.render_mode = render_mode
        self.action_space = self.config.action_space()
        self.observation_space = self.config.observation_space()
        self._q: np.ndarray | None = None
        self._target = np.zeros(2)
        self._distance = 0.0
        self._steps = 0
        self._renderer: _ArmRenderer | None = None

    @property
    def angles(self) -> np.ndarray:
        """Current joint angles (N,), in [0, 2*pi)."""
        if self._q is None:
            raise ResetNeeded("call reset() first")
        return self._q.copy()

    @property
    def target(self) -> np.ndarray:
        """Current target (2,)."""
        return self._target.copy()

    @property
    def elapsed_steps(self) -> int:
        """Steps taken since the last reset."""
        return self._steps

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = {} if options is None else options
        unknown = set(options) - _RESET_OPTIONS
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; expected some of {sorted(_RESET_OPTIONS)}")
        n = self.config.n_joints
        target = as_finite_array(options["target"], "target", ((2,),)) if "target" in options else None
        if target is not None:
            check_reachable(target, self.config)
        q = np.zeros(n)
        if "angles" in options:
            q = wrap_to_2pi(as_finite_array(options["angles"], "angles", ((n,),), MAX_ABS_ANGLE))

        super().reset(seed=seed)
        self._target = sample_reachable_targets(self.np_random, (), self.config) if target is None else target
        self._q = q
        self._steps = 0
        ee, distance = end_effector_and_distance(q, self._target, self.config.lengths)
        self._distance = float(distance)
        if self.render_mode == "human":
            self.render()
        return make_observation(self._target, ee, q), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._q is None:
            raise ResetNeeded("call reset() before step()")
        action = validate_action(action, cast(tuple[int, ...], self.action_space.shape))  # a Box's shape
        q, ee, distance, reward, success = arm_transition(self._q, action, self._target, self.config)
        self._q = q
        self._steps += 1
        self._distance = float(distance)
        if self.render_mode == "human":
            self.render()
        truncated = self._steps >= self.config.n_time_steps
        return make_observation(self._target, ee, q), float(reward), bool(success), truncated, self._info()

    def _info(self) -> dict[str, Any]:
        return {"distance": self._distance, "success": self._distance <= self.config.epsilon}

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn('render() called without a render_mode; pass render_mode="rgb_array" or "human"')
            return None
        if self._q is None:
            raise ResetNeeded("call reset() before render()")
        if self._renderer is None:
            self._renderer = _ArmRenderer(
                self.config.lengths, self.config.epsilon, self.render_mode == "human", self.metadata["render_fps"]
            )
        caption = f"step {self._steps}  distance {self._distance:.3f}"
        return self._renderer.draw(self._q, self._target, caption)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class PlanarArmVectorEnv(gym.vector.VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """A batch of `num_envs` independent `PlanarArmEnv` arms stepped together in numpy.

    Same task, arguments and semantics as `PlanarArmEnv` (see there), plus `num_envs`.
    Observations are `(num_envs, 4 + N)` float32, actions `(num_envs, N)`; rewards (float64),
    terminated and truncated are `(num_envs,)` arrays; infos hold `"distance"` and `"success"`
    arrays with their `"_distance"` / `"_success"` masks (Gymnasium's vector-info style).

    Autoreset follows `AutoresetMode.NEXT_STEP`: the step after an arm's episode ended ignores
    its action, resets it (start pose, fresh random target) and returns its reset observation
    with reward 0 and terminated = truncated = False.

    `reset(options=...)` accepts `"target"` of shape (2,) or (num_envs, 2), `"angles"` of shape
    (N,) or (num_envs, N), and `"reset_mask"`, a bool (num_envs,) array selecting which arms to
    reset (the others keep their state). One generator, seeded by `reset(seed=...)`, serves the
    whole batch. `render_mode="rgb_array"` renders arm 0 only, as a one-frame tuple.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30, "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(self, n_joints: int, num_envs: int = 1, render_mode: str | None = None, **task_args: Any) -> None:
        """``task_args`` are `PlanarArmEnv`'s remaining arguments (segment_length, ..., target_distribution)."""
        self.config = validate_env_args(n_joints, **task_args)
        self.num_envs = require_int("num_envs", num_envs, 1)
        require_choice("render_mode", render_mode, (None, *self.metadata["render_modes"]))
        self.render_mode = render_mode
        self.single_action_space = self.config.action_space()
        self.single_observation_space = self.config.observation_space()
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._q: np.ndarray | None = None
        self._target = np.zeros((self.num_envs, 2))
        self._distance = np.zeros(self.num_envs)
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._renderer: _ArmRenderer | None = None

    @property
    def angles(self) -> np.ndarray:
        """Current joint angles (num_envs, N), in [0, 2*pi)."""
        if self._q is None:
            raise ResetNeeded("call reset() first")
        return self._q.copy()

    @property
    def target(self) -> np.ndarray:
        """Current targets (num_envs, 2)."""
        return self._target.copy()

    @property
    def elapsed_steps(self) -> np.ndarray:
        """Steps taken by each arm since its last reset (num_envs,)."""
        return self._steps.copy()

    def _reset_mask(self, options: dict[str, Any]) -> np.ndarray:
        if "reset_mask" not in options:
            return np.ones(self.num_envs, dtype=np.bool_)
        mask = options["reset_mask"]
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
            raise ValueError(f"reset_mask must be a bool numpy array of shape ({self.num_envs},), got {mask!r}")
        if not mask.any():
            raise ValueError("reset_mask must select at least one environment")
        if self._q is None and not mask.all():
            raise ValueError("a partial reset (reset_mask) needs a full reset first")
        return mask

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = {} if options is None else options
        unknown = set(options) - _RESET_OPTIONS - {"reset_mask"}
        if unknown:
            expected = sorted(_RESET_OPTIONS | {"reset_mask"})
            raise ValueError(f"unknown reset options {sorted(unknown)}; expected some of {expected}")
        mask = self._reset_mask(options)
        count = int(mask.sum())
        b, n = self.num_envs, self.config.n_joints
        target = None
        if "target" in options:
            target = np.broadcast_to(as_finite_array(options["target"], "target", ((2,), (b, 2))), (b, 2))[mask]
            check_reachable(target, self.config)
        q = np.zeros((count, n))
        if "angles" in options:
            angles = as_finite_array(options["angles"], "angles", ((n,), (b, n)), MAX_ABS_ANGLE)
            q = wrap_to_2pi(np.broadcast_to(angles, (b, n))[mask])

        super().reset(seed=seed)
        if self._q is None:
            self._q = np.zeros((b, n))
        self._target[mask] = sample_reachable_targets(self.np_random, count, self.config) if target is None else target
        self._q[mask] = q
        self._steps[mask] = 0
        self._autoreset[mask] = False
        ee, self._distance = end_effector_and_distance(self._q, self._target, self.config.lengths)
        return make_observation(self._target, ee, self._q), self._infos(self._distance <= self.config.epsilon)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._q is None:
            raise ResetNeeded("call reset() before step()")
        actions = validate_action(actions, cast(tuple[int, ...], self.action_space.shape))  # a Box's shape
        q = apply_action(self._q, actions, self.config)
        steps = self._steps + 1
        target = self._target
        restart = self._autoreset
        if restart.any():
            target = target.copy()
            target[restart] = sample_reachable_targets(self.np_random, int(restart.sum()), self.config)
            q[restart] = 0.0
            steps[restart] = 0
        ee, distance = end_effector_and_distance(q, target, self.config.lengths)
        rewards, success = compute_reward(distance, self.config)
        terminated = success.copy()
        truncated = steps >= self.config.n_time_steps
        rewards[restart] = 0.0
        terminated[restart] = False
        truncated[restart] = False

        self._q, self._target, self._steps, self._distance = q, target, steps, distance
        self._autoreset = terminated | truncated
        return make_observation(target, ee, q), rewards, terminated, truncated, self._infos(success)

    def _infos(self, success: np.ndarray) -> dict[str, Any]:
        present = np.ones(self.num_envs, dtype=np.bool_)
        return {"distance": self._distance.copy(), "success": success, "_distance": present, "_success": present.copy()}

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            gym.logger.warn('render() called without a render_mode; pass render_mode="rgb_array"')
            return None
        if self._q is None:
            raise ResetNeeded("call reset() before render()")
        if self._renderer is None:
            self._renderer = _ArmRenderer(self.config.lengths, self.config.epsilon, False, self.metadata["render_fps"])
        caption = f"arm 0  step {self._steps[0]}  distance {self._distance[0]:.3f}"
        frame = self._renderer.draw(self._q[0], self._target[0], caption)
        assert frame is not None  # an off-screen renderer (not human mode) always returns its frame
        return (frame,)

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class SeededArms:
    """S arms of one task stepped as one numpy batch, each drawing its targets from its own generator.

    Unlike ``PlanarArmVectorEnv`` (one generator for the batch, autoreset), arm s has its own generator
    (seeded like ``PlanarArmEnv.reset(seed=...)``), so its targets are those a single environment seeded
    the same way draws, and the caller resets and steps only the arms it names (``members``): a
    population's seed plays the same episodes whatever seeds share it. No argument checks: the caller
    passes actions of its own policies and a ``PlanarArmConfig`` from ``validate_env_args``.
    """

    def __init__(self, config: PlanarArmConfig, env_seeds: list[int]) -> None:
        self.config = config
        self.n = len(env_seeds)
        self.rngs = [gym.utils.seeding.np_random(seed)[0] for seed in env_seeds]
        self.q = np.zeros((self.n, self.config.n_joints))
        self.target = np.zeros((self.n, 2))
        self.steps = np.zeros(self.n, dtype=np.int64)

    def reset(self, members: np.ndarray) -> np.ndarray:
        """Start a new episode for the arms in ``members`` (indices): pose 0, a fresh target each."""
        for s in members:
            self.target[s] = sample_reachable_targets(self.rngs[s], (), self.config)
        self.q[members] = 0.0
        self.steps[members] = 0
        ee, _ = end_effector_and_distance(self.q[members], self.target[members], self.config.lengths)
        return make_observation(self.target[members], ee, self.q[members])

    def step(
        self, members: np.ndarray, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step the arms in ``members`` with ``actions`` (len(members), N); obs, rewards, terminated,
        truncated, distances of those arms (``PlanarArmEnv.step``'s values)."""
        target = self.target[members]
        q, ee, distance, reward, success = arm_transition(self.q[members], actions, target, self.config)
        self.q[members] = q
        self.steps[members] += 1
        truncated = self.steps[members] >= self.config.n_time_steps
        return make_observation(target, ee, q), reward, success, truncated, distance
