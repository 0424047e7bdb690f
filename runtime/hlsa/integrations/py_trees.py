"""A py_trees behaviour tree that learns: the HLSA's choices as nodes of a py_trees tree.

`learning_tree(learner, behaviours)` gives a composite, `LearningEpisode`, to put
in your tree (or to be its root). One root tick to completion of it is one
episode of the HLSA, and its shape follows the semantics (derive, then apply):

* ticked afresh, it asks the learner to begin an episode (with the state your
  robot reports: `observe` or the blackboard entry `state_key`), which fixes
  the believed state and derives the task: the learner samples every
  conflicting subset's production up front. The episode's children become
  that derivation: one `ProductionNode` per production used, in order,
  holding one `ActionStep` per primitive task of the production (for a
  context-free command the derivation is a tree, and so are the nodes: one
  child, the start symbol's production, whose node holds a step per
  primitive task and the node of each nonterminal's production in the order
  of its symbols, so that ticking them runs the task in order);
* each `ActionStep`, when it starts, asks the learner for the action of its
  primitive task (sampled from q at that moment, as `Episode.next` does) and
  runs the behaviour you gave for that action (a py_trees behaviour, or a
  callable); when the behaviour ends, its SUCCESS or FAILURE is reported;
* with `on_failure = "continue"` (the default option) every step runs and a
  production fails if one of its steps failed; with `"abort"` the first
  failure ends the episode;
* when the last step is done the episode is learned from (`Episode.end`),
  committed to the `store` if you gave one (`hlsa.Store`, as `grammarc run
  --db` does: one transaction per episode, resumable), and the composite
  returns SUCCESS if every executed action succeeded, else FAILURE. The next
  tick afresh begins the next episode.

A behaviour may take many ticks (RUNNING): the episode resumes at the running
step. If a parent stops the episode before it ends (a higher-priority branch
preempts it), the episode is discarded: nothing is learned from it, and the
learner's state and random generator are put back, so that the next episode is
the same one. The learner's random draws happen in exactly the order of
`Learner.run_episode`, so a tree ticked against the built-in `Simulator`
learns, bit for bit, what `learner.run(simulator, n)` learns.

The tree works with py_trees' own machinery: `py_trees.trees.BehaviourTree`
and its tick loop, visitors (they see every node ticked, steps and your
behaviours included), `py_trees.display.ascii_tree`, `unicode_tree` and
`dot_tree`, and the blackboard (the episode writes `/hlsa/<name>/episode`,
`task`, `action` and `record`). `setup` and `shutdown` reach your behaviours
even when they are not in the tree at that moment.

Needs py_trees (`pip install 'grammarc[bt]'`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

from ..engines.learner import Episode, EpisodeRecord, Learner
from ..errors import OptionsError

try:
    import py_trees
    from py_trees.common import Status
except ImportError:  # pragma: no cover - the module stays importable; learning_tree says why
    py_trees = None
    _Behaviour: Any = object
    _Composite: Any = object
else:
    _Behaviour = py_trees.behaviour.Behaviour
    _Composite = py_trees.composites.Composite

__all__ = ["ActionStep", "CallableAction", "LearningEpisode", "ProductionNode",
           "learning_tree"]

#: What a behaviour of an action may be: a py_trees behaviour, or a callable without
#: arguments returning a bool (success) or a py_trees Status (RUNNING: call again).
Behaviours = Mapping[str, Any] | Callable[[str, str], Any]


def _need_py_trees() -> None:
    if py_trees is None:
        raise OptionsError("hlsa.integrations.py_trees needs py_trees: "
                           "pip install 'grammarc[bt]' (or py_trees>=2.2)")


class CallableAction(_Behaviour):  # type: ignore[misc]
    """A leaf that calls `function()` each tick: True/False (or a py_trees Status) is its
    status."""

    def __init__(self, name: str, function: Callable[[], Any]) -> None:
        super().__init__(name)
        self.function = function

    def update(self) -> Any:
        result = self.function()
        if isinstance(result, Status):
            return result
        if isinstance(result, bool | np.bool_):
            return Status.SUCCESS if result else Status.FAILURE
        raise OptionsError(f"the behaviour of {self.name} returned {result!r}, not True, "
                           f"False or a py_trees Status")


class ActionStep(_Composite):  # type: ignore[misc]
    """One primitive task of the derived task: asks the learner for its action when it
    starts, runs that action's behaviour (its only child while it runs), reports the
    outcome."""

    def __init__(self, owner: LearningEpisode, primitive: str) -> None:
        super().__init__(primitive)
        self.owner = owner
        self.primitive = primitive
        #: the action chosen for this step (None until it starts)
        self.action: str | None = None

    def tick(self) -> Iterator[Any]:
        episode = self.owner.episode
        if self.status != Status.RUNNING:
            if episode is None:
                raise OptionsError(f"step {self.primitive} ticked outside an episode")
            step = episode.next()
            if step is None or step.primitive != self.primitive:
                raise OptionsError(f"the learner's next step is {step}, not primitive task "
                                   f"{self.primitive}: the episode's steps ran out of order")
            self.action = step.action
            self.name = f"{step.primitive}: {step.action}"
            self.owner._blackboard_set("action", f"{step.primitive}/{step.action}")
            self._attach(self.owner._behaviour(step.primitive, step.action))
            self.initialise()
        child = self.children[0]
        yield from child.tick()
        if child.status == Status.RUNNING:
            self.status = Status.RUNNING
            yield self
            return
        ok = child.status == Status.SUCCESS
        if child.status != Status.SUCCESS and child.status != Status.FAILURE:
            raise OptionsError(f"the behaviour of {self.action} ended {child.status}, not "
                               f"SUCCESS or FAILURE")
        assert episode is not None
        episode.report(ok)
        self.stop(Status.SUCCESS if ok else Status.FAILURE)
        yield self

    def _attach(self, behaviour: Any) -> None:
        for old in list(self.children):
            self.remove_child(old)
        if behaviour.parent is not None:
            behaviour.parent.remove_child(behaviour)
        if behaviour.status != Status.INVALID:
            behaviour.stop(Status.INVALID)
        self.add_child(behaviour)


class _InOrder(_Composite):  # type: ignore[misc]
    """Children in order, resuming at a running one: all of them with `on_failure =
    "continue"` (FAILURE if one failed), up to the first failure with `"abort"`."""

    owner: LearningEpisode

    def _start(self) -> None:
        """Called when ticked afresh, before the first child."""

    def _finish(self) -> None:
        """Called when the last child is done, before the status is set."""

    def tick(self) -> Iterator[Any]:
        if self.status != Status.RUNNING:
            self._start()
            self._failed = False
            self.current_child = self.children[0] if self.children else None
            self.initialise()
        abort = self.owner.learner.options.on_failure == "abort"
        while self.current_child is not None:
            child = self.current_child
            yield from child.tick()
            if child.status == Status.RUNNING:
                self.status = Status.RUNNING
                yield self
                return
            if child.status == Status.FAILURE:
                self._failed = True
                if abort:
                    break
            k = self.children.index(child) + 1
            self.current_child = self.children[k] if k < len(self.children) else None
        self._finish()
        self.stop(Status.FAILURE if self._failed else Status.SUCCESS)
        yield self


class ProductionNode(_InOrder):
    """One production of the derivation, with one step per primitive task (and, in a
    context-free command, the node of each nonterminal's production, in place)."""

    def __init__(self, owner: LearningEpisode, text: str, steps: list[Any]) -> None:
        super().__init__(text, steps)
        self.owner = owner
        self._failed = False


class LearningEpisode(_InOrder):
    """An HLSA episode as a py_trees composite (see the module's description)."""

    def __init__(self, learner: Learner, behaviours: Behaviours, *, store: Any = None,
                 observe: Callable[[], str | None] | None = None, state_key: str | None = None,
                 snapshot: Callable[[], Any] | None = None,
                 on_record: Callable[[EpisodeRecord], None] | None = None,
                 name: str | None = None) -> None:
        _need_py_trees()
        lay = learner.layout
        command = lay.commands[learner.command]
        super().__init__(name or command)
        self.learner = learner
        self.store = store
        self.observe, self.state_key, self.snapshot = observe, state_key, snapshot
        self.on_record = on_record
        self.owner = self
        #: the open episode (None between episodes)
        self.episode: Episode | None = None
        #: the last completed episode's record
        self.record: EpisodeRecord | None = None
        self._reported: str | None = None
        self._failed = False
        self._single: Callable[[str, str], Any] | None = None
        self._behaviours: dict[str, Any] = {}
        used = [a for e in lay.used_primitives(learner.command)
                for a in (lay.actions[i] for i in lay.primitive_actions[e])]
        if callable(behaviours) and not isinstance(behaviours, Mapping):
            self._single = behaviours
        else:
            missing = [a for a in used if a not in behaviours]
            unknown = sorted(set(behaviours) - set(lay.actions))
            if missing or unknown:
                raise OptionsError(
                    "behaviours: " + "; ".join(
                        ([f"no behaviour for action(s) {', '.join(missing)}"] if missing
                         else []) + ([f"no such action(s): {', '.join(unknown)}"] if unknown
                                     else [])))
            for a in used:
                b = behaviours[a]
                if isinstance(b, py_trees.behaviour.Behaviour):
                    self._behaviours[a] = b
                elif callable(b):
                    self._behaviours[a] = CallableAction(a, b)
                else:
                    raise OptionsError(f"behaviours[{a!r}] is {b!r}: give a py_trees "
                                       f"behaviour or a callable")
        self._bb_name = f"/hlsa/{self.name}"
        self.blackboard = self.attach_blackboard_client(name=self.name)
        for key in ("episode", "task", "action", "record"):
            self.blackboard.register_key(f"{self._bb_name}/{key}",
                                         access=py_trees.common.Access.WRITE)
        if state_key is not None:
            self.blackboard.register_key(state_key, access=py_trees.common.Access.READ)

    # -- the user's behaviours ------------------------------------------------------------

    def _behaviour(self, primitive: str, action: str) -> Any:
        if self._single is not None:
            fn = self._single
            return CallableAction(action, lambda: fn(primitive, action))
        return self._behaviours[action]

    def setup(self, **kwargs: Any) -> None:
        """Set up every behaviour of an action (also those not in the tree now)."""
        for b in self._behaviours.values():
            b.setup(**kwargs)

    def shutdown(self) -> None:
        """Shut down every behaviour of an action; discard an episode still open."""
        self._discard()
        for b in self._behaviours.values():
            b.shutdown()

    def _blackboard_set(self, key: str, value: Any) -> None:
        self.blackboard.set(f"{self._bb_name}/{key}", value)

    # -- ticking ---------------------------------------------------------------------------

    def _reported_state(self) -> str | None:
        if self.observe is not None:
            return self.observe()
        if self.state_key is not None and self.blackboard.exists(self.state_key):
            value = self.blackboard.get(self.state_key)
            return None if value is None else str(value)
        return None

    def _start(self) -> None:
        """Begin an episode: the derivation becomes the children."""
        self.remove_all_children()
        self._reported = self._reported_state()
        ep = self.learner.begin(self._reported)
        self.episode = ep
        lay = self.learner.layout
        c = self.learner.command
        first = lay.command_productions(c).start
        ids = [lay.production_text.index(text, first) for text in ep.derivation]
        if lay.command_context_free[c]:
            self.add_child(self._tree(ids))
        else:
            for i in ids:
                steps = [ActionStep(self, lay.primitives[e]) for e in lay.production_terminals[i]]
                self.add_child(ProductionNode(self, lay.production_text[i], steps))
        self._blackboard_set("episode", ep.index)
        self._blackboard_set("task", list(ep.task))

    def _tree(self, derivation: list[int]) -> ProductionNode:
        """A context-free derivation as nested nodes: each production's node holds, in the
        order of its symbols, a step per primitive task and the node of the production
        used for each nonterminal (the derivation is their preorder)."""
        lay = self.learner.layout
        it = iter(derivation)

        def node(i: int) -> ProductionNode:
            kids: list[Any] = [ActionStep(self, lay.primitives[s]) if s >= 0 else node(next(it))
                               for s in lay.production_symbols[i]]
            return ProductionNode(self, lay.production_text[i], kids)

        return node(next(it))

    def _finish(self) -> None:
        """Learn from the episode (and commit it)."""
        ep = self.episode
        assert ep is not None
        try:
            record = ep.end()
        finally:
            self.episode = None
        if self.store is not None:
            self.store.commit(self.learner, record, reported=self._reported,
                              env_snapshot=None if self.snapshot is None else self.snapshot())
        self.record = record
        self._blackboard_set("record", record.to_dict())
        if self.on_record is not None:
            self.on_record(record)

    def _discard(self) -> None:
        if self.episode is not None and not self.episode.closed:
            self.episode.discard()
        self.episode = None

    def terminate(self, new_status: Any) -> None:
        if new_status == Status.INVALID:  # stopped from outside before the episode ended
            self._discard()


def learning_tree(learner: Learner, behaviours: Behaviours, **options: Any) -> LearningEpisode:
    """The composite of one learning episode of `learner`'s command; see `LearningEpisode`.

    `behaviours` maps every action of the primitive tasks the command uses to a py_trees
    behaviour or a callable (`() -> bool`); or it is one callable
    `(primitive, action) -> bool`, e.g. a `hlsa.Simulator`'s `execute`. Options:
    `store` (a `hlsa.Store` to commit each episode to), `observe` (`() -> state or None`,
    e.g. the simulator's), `state_key` (a blackboard entry with the reported state),
    `snapshot` (`() -> JSON`, the environment's snapshot to store with each episode),
    `on_record` (called with each episode's record), `name`.
    """
    _need_py_trees()
    return LearningEpisode(learner, behaviours, **options)
