"""ContextFlow from Python: the engine between a planner and its executors.

Load a project, check it, make an engine, and either decide once on a packet
or step a ``Session`` with observations while your own executors act::

    import contextflow as cf

    project = cf.Project.load()                 # the embedded defaults
    engine = project.engine()
    wf = engine.instantiate("Walk out of the bedroom and stop at the sink.")
    d = engine.decide(wf, {"region": "hallway", "progress": 0.9})
    print(d.row, d.text, d.explanation)

Bad input raises ``ContextFlowError``, which carries the located diagnostics
(``file``, ``line``, ``column``, ``diagnostics``) and renders as
``contextflow check`` prints them. See ``python/README.md``.
"""

from typing import Any, Dict, Optional, Protocol, runtime_checkable

from ._contextflow import (
    TRACE_VERSION,
    ContextFlowError,
    Decision,
    Diagnostic,
    Engine,
    Outcome,
    Packet,
    Project,
    Session,
    Workflow,
    bench_rust_decide,
    replay,
)

__all__ = [
    "TRACE_VERSION",
    "ContextFlowError",
    "Decision",
    "Diagnostic",
    "Engine",
    "Executor",
    "Outcome",
    "Packet",
    "Project",
    "Session",
    "Workflow",
    "replay",
]


@runtime_checkable
class Executor(Protocol):
    """What a ``Session`` drives: the executors, behind one object.

    The engine never runs an executor itself. When an update hands a stage
    to a carrier, the session calls ``start`` (or ``reassign``, else ``stop``
    then ``start``) with the executor's name from the schema's
    ``executors { ... }`` block and the stage's goal as a dict: ``stage``
    (its id), ``goal`` (the instruction's words), ``action`` and ``target``.
    ``report`` is read once at the start of each ``Session.step``.
    """

    def start(self, executor: str, goal: Dict[str, Any]) -> None:
        """Run ``executor`` on ``goal``."""

    def stop(self) -> None:
        """Stop the current executor."""

    def restart(self) -> None:
        """Run the current executor again on the same goal."""

    def report(self) -> Dict[str, Any]:
        """The current executor's own view: ``status`` (idle, running,
        succeeded, failed, blocked), ``progress`` and ``confidence`` (0..1),
        ``recovering`` (bool)."""
        ...


def version() -> Optional[str]:
    """The installed package's version."""
    try:
        from importlib.metadata import version as _v

        return _v("contextflow")
    except Exception:  # not installed as a distribution (a source tree)
        return None
