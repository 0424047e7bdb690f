"""The `gymnasium` backend: a Gymnasium environment as the environment of a machine.

One HLSA episode is one Gymnasium episode. `observe()` calls `env.reset()`
(the first reset of the backend is seeded, `reset(seed=...)`, later ones are
not, as Gymnasium wants) and reports the state read from the reset's `info`
(`state_key`) or from its observation (`state_fn`), else None. Each
`execute(primitive, action)` is one `env.step(a)` with the discrete action `a`
the user mapped to the primitive action; its success is `info["is_success"]`
(the Gymnasium-Robotics convention; bools, or numbers exactly 0 or 1) or
`reward >= threshold`. When the environment terminates or truncates before
the task's primitives are all executed, `on_done` decides what the rest does:
`fail` (default: each fails without a step, as the attempt is over), `reset`
(a new, unseeded Gymnasium episode continues the task) or `error` (a
BackendError: the episode is broken and nothing is learned from it).

Only `Discrete` action spaces are supported (wrap others in a
`gymnasium.ActionWrapper` from a Discrete space). Gymnasium is imported only
when the backend is made; without it the message says
`pip install 'grammarc[gym]'`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import BackendError
from ..model.machine import Machine
from ._common import EpisodeCounter, MachineNames, describe
from ._options import as_float, as_int, as_json, as_str, is_attr_spec, load_attr, resolve_object

__all__ = ["ON_DONE", "SUCCESS", "GymnasiumEnvironment", "first_seed", "make", "parse_actions"]

SUCCESS = ("info", "reward")
ON_DONE = ("fail", "reset", "error")
_LABEL = "gymnasium backend"


def _gymnasium() -> Any:
    try:
        import gymnasium
    except ImportError:
        raise BackendError("the gymnasium backend needs Gymnasium: "
                           "pip install 'grammarc[gym]'") from None
    return gymnasium


def first_seed(seed: int, episode: int) -> int:
    """The seed of the backend's first reset: `seed` at episode 0, else one drawn from both
    (a resumed run does not replay the random stream of the run's start)."""
    if episode == 0:
        return seed
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


class GymnasiumEnvironment:
    """An `Environment` over a Gymnasium env with a mapping of actions to discrete actions."""

    def __init__(self, machine: Machine, env: Any, actions: dict[str, int], *,
                 success: str = "info", success_key: str = "is_success",
                 threshold: float | None = None, state_key: str | None = None,
                 state_fn: Callable[[Any], Any] | None = None, seed: int = 0,
                 on_done: str = "fail") -> None:
        self.names = MachineNames(machine)
        self.env = env
        self.actions = dict(actions)
        self.success = success
        self.success_key = success_key
        self.threshold = threshold
        self.state_key = state_key
        self.state_fn = state_fn
        self.seed = seed
        self.on_done = on_done
        self._count = EpisodeCounter()
        self._seeded = False
        self._done = False
        self._started = False
        self._closed = False

    @property
    def label(self) -> str:
        """`gymnasium backend (StrutCellEnv)`, for messages."""
        spec = getattr(self.env, "spec", None)
        name = getattr(spec, "id", None) or type(getattr(self.env, "unwrapped", self.env)).__name__
        return f"{_LABEL} ({name})"

    def _check_open(self, what: str) -> None:
        if self._closed:
            raise BackendError(f"{self.label}: {what} after close()")

    def set_episode(self, index: int) -> None:
        """The index of the next episode (for the first seed and for messages)."""
        self._count.set(index)

    def observe(self) -> str | None:
        """Reset the Gymnasium environment (seeded the first time); the state it reports."""
        self._check_open("observe()")
        episode = self._count.start()
        seed = None if self._seeded else first_seed(self.seed, episode)
        where = f"{self.label}: {self._count.where()}: reset(seed={seed})"
        obs, info = self._reset(seed, where)
        self._seeded = True
        self._started = True
        if self.state_key is not None:
            value = info.get(self.state_key)
            return self.names.state_from_index_or_name(
                value, f"{where}: info[{self.state_key!r}]")
        if self.state_fn is not None:
            try:
                value = self.state_fn(obs)
            except Exception as exc:
                raise BackendError(f"{where}: state_fn raised {type(exc).__name__}: {exc}") \
                    from exc
            return self.names.state_from_index_or_name(value, f"{where}: state_fn returned")
        return None

    def _reset(self, seed: int | None, where: str) -> tuple[Any, dict[str, Any]]:
        try:
            out = self.env.reset(seed=seed)
        except Exception as exc:
            raise BackendError(f"{where} raised {type(exc).__name__}: {exc}") from exc
        if not (isinstance(out, tuple) and len(out) == 2 and isinstance(out[1], dict)):
            raise BackendError(f"{where} returned {describe(out)}, not (observation, info) as "
                               f"Gymnasium's reset does")
        self._done = False
        return out[0], out[1]

    def execute(self, primitive: str, action: str) -> bool:
        """One `env.step` with the action's discrete action; its success."""
        self._check_open("execute()")
        self.names.check_step(self.label, primitive, action)
        if not self._started:
            raise BackendError(f"{self.label}: execute({primitive!r}, {action!r}) before "
                               f"observe(): an episode starts with observe() (a reset)")
        where = f"{self.label}: {self._count.where(primitive, action)}"
        if self._done:
            if self.on_done == "error":
                raise BackendError(f"{where}: the Gymnasium episode ended (terminated or "
                                   f"truncated) before the task's primitives were all "
                                   f"executed (on_done=error)")
            if self.on_done == "fail":
                self._count.step += 1
                return False
            self._reset(None, f"{where}: reset() to continue the task (on_done=reset)")
        a = self.actions[action]
        try:
            out = self.env.step(a)
        except Exception as exc:
            raise BackendError(f"{where}: step({a}) raised {type(exc).__name__}: {exc}") \
                from exc
        if not (isinstance(out, tuple) and len(out) == 5):
            got = f"{len(out)} values" if isinstance(out, tuple) else describe(out)
            old = " (an old Gym environment?)" if isinstance(out, tuple) and len(out) == 4 else ""
            raise BackendError(f"{where}: step({a}) returned {got}, not (observation, reward, "
                               f"terminated, truncated, info) as Gymnasium's step does{old}")
        _, reward, terminated, truncated, info = out
        if not isinstance(info, dict):
            raise BackendError(f"{where}: step({a}) returned info {describe(info)}, not a dict")
        ok = self._success(reward, info, f"{where}: step({a})")
        self._done = bool(terminated) or bool(truncated)
        self._count.step += 1
        return ok

    def _success(self, reward: Any, info: dict[str, Any], where: str) -> bool:
        if self.success == "reward":
            if isinstance(reward, bool | np.bool_) \
                    or not isinstance(reward, int | float | np.number):
                raise BackendError(f"{where}: reward {describe(reward)} is not a number")
            r = float(reward)
            if math.isnan(r):
                raise BackendError(f"{where}: reward is NaN")
            assert self.threshold is not None
            return r >= self.threshold
        if self.success_key not in info:
            raise BackendError(f"{where}: info has no {self.success_key!r} (keys: "
                               f"{', '.join(map(str, info)) or 'none'}); report success there "
                               f"or use success=reward with a threshold")
        value = info[self.success_key]
        if isinstance(value, np.ndarray) and value.shape == ():
            value = value.item()
        if isinstance(value, bool | np.bool_):
            return bool(value)
        if isinstance(value, int | float | np.number) and float(value) in (0.0, 1.0):
            return float(value) == 1.0
        raise BackendError(f"{where}: info[{self.success_key!r}] is {describe(value)}, not a "
                           f"bool (or a number 0 or 1)")

    def end_episode(self, aborted: bool) -> None:
        """Nothing to do: the next `observe` resets the environment."""

    def reconnect(self) -> None:
        """Start over with a fresh Gymnasium episode at the next `observe` (always so)."""
        self._check_open("reconnect()")
        self._started = False
        self._done = False

    def close(self) -> None:
        """Close the Gymnasium environment once (also one that was passed in)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.env.close()
        except Exception as exc:
            raise BackendError(f"{self.label}: close() raised {type(exc).__name__}: "
                               f"{exc}") from exc


def parse_actions(machine: Machine, actions: Any, n: int, start: int = 0) -> dict[str, int]:
    """The mapping primitive action -> discrete action, checked against the machine and the
    action space `Discrete(n, start)`: a dict, `a31:0,a32:1,...`, JSON text or a .json file."""
    if isinstance(actions, str) and not actions.strip().startswith(("{", "[")) \
            and not actions.endswith(".json"):
        mapping: Any = {}
        for item in filter(None, (x.strip() for x in actions.split(","))):
            name, sep, value = item.partition(":")
            if not sep:
                raise BackendError(f"{_LABEL}: option actions: {item!r} is not ACTION:INDEX "
                                   f"(e.g. actions=a31:0,a32:1)")
            mapping[name.strip()] = value.strip()
    else:
        mapping = as_json("gymnasium", "actions", actions)
    if not isinstance(mapping, dict):
        raise BackendError(f"{_LABEL}: option actions must map each action of the machine to "
                           f"a discrete action, not {describe(mapping)}")
    names = MachineNames(machine)
    known = list(names.action_primitive)
    problems = []
    out: dict[str, int] = {}
    for name, value in mapping.items():
        if name not in names.action_primitive:
            near = difflib.get_close_matches(str(name), known, n=1)
            problems.append(f"{name!r} is not an action of machine {machine.name}"
                            + (f" (did you mean {near[0]}?)" if near else ""))
            continue
        try:
            index = as_int("gymnasium", f"actions.{name}", value)
        except BackendError:
            problems.append(f"{name}: {value!r} is not a whole number")
            continue
        if not start <= index < start + n:
            problems.append(f"{name}: {index} is outside the action space "
                            f"Discrete({n}{f', start={start}' if start else ''})")
            continue
        out[name] = index
    missing = [a for a in known if a not in mapping]
    if missing:
        problems.append(f"no discrete action for {', '.join(missing)} (every action of the "
                        f"machine needs one)")
    if problems:
        raise BackendError(f"{_LABEL}: option actions: " + "; ".join(problems))
    return out


def _load_env(gymnasium: Any, env: Any, kwargs: dict[str, Any]) -> Any:
    if isinstance(env, str) and not is_attr_spec(env):
        try:
            return gymnasium.make(env, **kwargs)
        except gymnasium.error.Error as exc:
            raise BackendError(f"{_LABEL}: gymnasium.make({env!r}) failed: {exc}") from None
    obj = load_attr("gymnasium", "env", env) if isinstance(env, str) else env
    if not isinstance(obj, gymnasium.Env) and callable(obj):
        try:
            obj = obj(**kwargs)
        except Exception as exc:
            raise BackendError(f"{_LABEL}: making the environment {env!r} raised "
                               f"{type(exc).__name__}: {exc}") from exc
    elif kwargs:
        raise BackendError(f"{_LABEL}: env_kwargs go with an env id or a class, not with an "
                           f"environment instance")
    if not (callable(getattr(obj, "reset", None)) and callable(getattr(obj, "step", None))):
        raise BackendError(f"{_LABEL}: {describe(obj)} is not a Gymnasium environment (it "
                           f"needs reset and step)")
    return obj


def make(machine: Machine, env: Any, actions: Any, success: str = "info",
         threshold: float | str | None = None, success_key: str = "is_success",
         state_key: str | None = None, state_fn: Any = None, seed: int | str = 0,
         on_done: str = "fail", env_kwargs: Any = None) -> GymnasiumEnvironment:
    """Adapt `env` (an instance, a Gymnasium id for `gymnasium.make`, or `module:attr`)."""
    gymnasium = _gymnasium()
    if success not in SUCCESS:
        raise BackendError(f"{_LABEL}: option success={success!r} must be one of "
                           f"{', '.join(SUCCESS)}")
    if on_done not in ON_DONE:
        raise BackendError(f"{_LABEL}: option on_done={on_done!r} must be one of "
                           f"{', '.join(ON_DONE)}")
    if success == "reward" and threshold is None:
        raise BackendError(f"{_LABEL}: success=reward needs threshold=NUMBER (success is "
                           f"reward >= threshold)")
    if success == "info" and threshold is not None:
        raise BackendError(f"{_LABEL}: threshold goes with success=reward")
    if state_key is not None and state_fn is not None:
        raise BackendError(f"{_LABEL}: give state_key or state_fn, not both")
    kwargs = {} if env_kwargs is None else as_json("gymnasium", "env_kwargs", env_kwargs)
    if not isinstance(kwargs, dict):
        raise BackendError(f"{_LABEL}: option env_kwargs must be a JSON object, not "
                           f"{describe(kwargs)}")
    fn = None if state_fn is None else resolve_object("gymnasium", "state_fn", state_fn)
    if fn is not None and not callable(fn):
        raise BackendError(f"{_LABEL}: state_fn {describe(fn)} is not callable")
    the_seed = as_int("gymnasium", "seed", seed, minimum=0)
    limit = None if threshold is None else as_float("gymnasium", "threshold", threshold)
    key = as_str("gymnasium", "success_key", success_key)
    skey = None if state_key is None else as_str("gymnasium", "state_key", state_key)
    made = _load_env(gymnasium, env, kwargs)
    try:
        space = made.action_space
        if not isinstance(space, gymnasium.spaces.Discrete):
            raise BackendError(f"{_LABEL}: the action space is {space}, not Discrete (wrap the "
                               f"environment in a gymnasium.ActionWrapper from a Discrete "
                               f"space, or use the python backend)")
        mapping = parse_actions(machine, actions, int(space.n), int(space.start))
    except BackendError:
        made.close()
        raise
    return GymnasiumEnvironment(machine, made, mapping, success=success, success_key=key,
                                threshold=limit, state_key=skey, state_fn=fn, seed=the_seed,
                                on_done=on_done)
