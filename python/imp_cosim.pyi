"""Write a participant of a co-simulation system on the IMP bus (docs/sdk.md)."""

from os import PathLike
from typing import Any, Callable, Mapping, Optional, Protocol, Sequence, Union

import numpy as np
import numpy.typing as npt

Values = npt.NDArray[np.float64]
ValuesByName = dict[str, Union[float, npt.NDArray[np.float64]]]
"""What `step` of a participant with `by_name = True` reads and writes: port name → float (an
array port: a float64 array of its `len` values)."""

class Port:
    """One port, made by `input` or `output`."""

    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> str:
        """`"input"` or `"output"`."""
    @property
    def unit(self) -> Optional[str]: ...
    @property
    def start(self) -> list[float]: ...
    @property
    def len(self) -> int:
        """The number of f64 values: 1 for a scalar."""
    @property
    def feedthrough(self) -> bool: ...

def input(name: str, unit: Optional[str] = None, start: float = 0.0, len: Optional[int] = None) -> Port:
    """An input: `start` until its source sends a value (the whole run when unconnected)."""

def output(
    name: str,
    unit: Optional[str] = None,
    start: float = 0.0,
    len: Optional[int] = None,
    feedthrough: bool = False,
) -> Port:
    """An output: with `feedthrough` it answers the same tick's inputs; without, it is the
    participant's state at the start of the tick (`start` before the first step)."""

class Run:
    """The run's settings, as `setup(run)` sees them."""

    run_id: str
    name: str
    step_s: float
    """The bus step [s]: tick k is at t = k * step_s."""
    pacing: str
    """`"realtime"` or `"afap"`."""

class Participant(Protocol):
    """What `run` serves: any object with these (setup is optional)."""

    ports: Sequence[Port]
    by_name: bool
    """Optional: True has `step` read and write `ValuesByName` dicts instead of arrays."""
    def setup(self, run: Run) -> None: ...
    def step(self, t: float, inputs: Values, outputs: Values) -> None:
        """Tick k at t = k * step_s [s]: read `inputs`, write into `outputs` (the same two
        float64 arrays every tick, one slot per value, an array port taking `len` slots; with
        `by_name`, two dicts by port name): outputs with feedthrough of tick k, the others (the
        state) of tick k+1."""

class FunctionParticipant:
    """A step function with its ports, made by `@participant(ports)`; still callable."""

    ports: Sequence[Port]
    by_name: bool
    def step(self, t: float, inputs: Any, outputs: Any) -> None: ...
    def __call__(self, *args: Any, **kwargs: Any) -> Any: ...

def participant(
    ports: Sequence[Port],
    by_name: bool = False,
) -> Callable[[Callable[[float, Any, Any], None]], FunctionParticipant]:
    """Decorates `def step(t, inputs, outputs)` into a participant with these ports; with
    `by_name`, `inputs` and `outputs` are `ValuesByName` dicts instead of arrays."""

class Error(Exception):
    """What ended a run early, other than the step's own exception."""

class RefusedError(Error):
    """Bad input, nothing ran: ports, settings, or a port list the run refused."""

class BusError(Error):
    """The run failed on the bus: orchestrator gone, time-out, shared-memory error."""

class OutputError(Error):
    """The step wrote an output the bus cannot carry: NaN or infinite; by name, also one taken
    out, one of another name, a non-number, or an array of another length."""

class Terminated(Error):
    """SIGTERM ended the participant; SIGINT raises KeyboardInterrupt instead."""

    signal: int

def run(participant: Participant, env: Optional[Mapping[str, str]] = None) -> None:
    """Serve `participant` in the run its IMP_* environment (or `env`) names, until the run ends."""

def main(participant: Participant) -> None:
    """`run`, then SystemExit with 2 for bad input, 130 for SIGINT, 128 + signal for SIGTERM,
    1 otherwise; returns when the run completed."""

def run_scenario(
    scenario: Union[str, PathLike],
    overrides: Optional[Mapping[str, Union[float, int, bool, str]]] = None,
    out: Optional[Union[str, PathLike]] = None,
    in_process: bool = False,
    args: Optional[Sequence[str]] = None,
    orchestrator: Optional[Union[str, PathLike]] = None,
) -> dict[str, Any]:
    """Run a scenario or system with `orchestrator run` (overrides as dotted keys, e.g.
    {"controller.kp": 0.13}); returns {"summary": dict, "trace": {column: array} or a pandas
    DataFrame, "out": path, "report": str}. RefusedError for bad input, Error for a failed run."""
