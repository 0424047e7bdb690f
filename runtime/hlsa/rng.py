"""Randomness: seeds to generators, a run's independent streams, generators as JSON.

No global random state anywhere in hlsa: every stochastic function takes a
seed or a `numpy.random.Generator`. A run's seed is split with
`numpy.random.SeedSequence.spawn` into independent streams (the learners'
choices, the environment). Generators travel as JSON (`generator_state`,
`set_generator_state`, `generator_from_state`): that is how a saved learner,
a learning database and the simulator's snapshot keep them.

>>> a, b = seed_streams(7)
>>> g = generator_from_state(generator_state(a))
>>> g.random() == a.random()
True
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import OptionsError, StoreRefusedError

__all__ = [
    "generator_from_state",
    "generator_state",
    "make_rng",
    "seed_streams",
    "set_generator_state",
]

_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")


def make_rng(seed: int | np.random.Generator) -> np.random.Generator:
    """A Generator from a seed (or the Generator itself); no global random state."""
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise OptionsError(f"seed must be a non-negative whole number or a numpy Generator, "
                           f"not {seed!r}")
    return np.random.default_rng(int(seed))


def seed_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The learner's and the environment's independent random generators for a run's seed
    (derived as `simulate` derives its streams)."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise OptionsError(f"seed must be a non-negative whole number, not {seed!r}")
    learn_seq, env_seq = np.random.SeedSequence(int(seed)).spawn(2)
    return (np.random.Generator(np.random.PCG64(learn_seq)),
            np.random.Generator(np.random.PCG64(env_seq)))


def _plain(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return {"__ndarray__": x.tolist(), "dtype": str(x.dtype)}
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.integer):
        return int(x)
    return x


#: Array types a generator state may hold (anything else is not a numpy generator's).
_DTYPES = ("uint32", "uint64", "int32", "int64")


def _unplain(x: Any) -> Any:
    if isinstance(x, dict):
        if "__ndarray__" in x:
            if x.get("dtype") not in _DTYPES:  # never hand numpy an untrusted dtype string
                raise ValueError(f"an array of dtype {str(x.get('dtype'))[:20]!r}")
            return np.array(x["__ndarray__"], dtype=np.dtype(x["dtype"]))
        return {k: _unplain(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_unplain(v) for v in x]
    return x


def generator_state(rng: np.random.Generator) -> dict[str, Any]:
    """The state of a numpy Generator's bit generator as JSON-able data."""
    return _plain(rng.bit_generator.state)  # type: ignore[no-any-return]


def set_generator_state(rng: np.random.Generator, data: Any) -> None:
    """Put a Generator back to a `generator_state` (StoreRefusedError if it does not fit)."""
    name = type(rng.bit_generator).__name__
    if not isinstance(data, dict) or data.get("bit_generator") != name:
        got = data.get("bit_generator") if isinstance(data, dict) else type(data).__name__
        raise StoreRefusedError(f"random generator state is not that of a {name} (it is "
                                f"{str(got)[:40]!r})")
    try:
        rng.bit_generator.state = _unplain(data)
    except (TypeError, ValueError, KeyError, OverflowError, RecursionError) as exc:
        raise StoreRefusedError(f"corrupt random generator state: {str(exc)[:200]}") from None


def generator_from_state(data: Any) -> np.random.Generator:
    """A new Generator in the state `data` (from `generator_state`)."""
    name = data.get("bit_generator") if isinstance(data, dict) else None
    if name not in _BIT_GENERATORS:
        raise StoreRefusedError(f"unknown random bit generator {str(name)[:40]!r} (known: "
                                f"{', '.join(_BIT_GENERATORS)})")
    rng = np.random.Generator(getattr(np.random, name)())
    set_generator_state(rng, data)
    return rng
