"""The planner beside the servo loop: in the loop's thread, or in a process of its own.

Every command period the run loop :meth:`~PlannerService.submit` s one
:class:`~wbmpc.planning.cycle.PlanRequest` (the plan being executed, the command and
what was measured), executes the current plan's ticks, and takes the answer with
:meth:`~PlannerService.result` when the plan is due (``t + planning_delay``). Both
services run the same :func:`~wbmpc.planning.cycle.plan_cycle` on a planner built by
the same function from the same scenario and settings, so an offline run gives the
same trace with either:

* :class:`InlinePlanner` plans at :meth:`submit`, in the loop's thread (the servo loop
  stops for the replan; ``--planner inline``).
* :class:`ProcessPlanner` plans in a child process (``--planner process``, the
  default): the loop's ticks run while it works. The child is started once and reused
  run after run (:func:`shared_process_planner`: once per process, so once per sweep
  worker); each run configures it anew. It keeps the full plans it made (with the
  IK's warm start) and the loop only the lean ones it executes, so a cycle sends a
  key instead of a plan. A child that dies or does not answer a cycle within ``timeout``
  s (its start-up: :data:`STARTUP_TIMEOUT`) raises :class:`PlannerDiedError`;
  :meth:`restart` starts a new one.

The child is a *spawned* process (a fresh interpreter: nothing of the loop's MuJoCo or
viewer state is inherited) running :func:`wbmpc.loop.planner_child.serve`; a command
line may start it before its own imports (:func:`~wbmpc.loop.planner_child.prestart`).
SI units: s.
"""

from __future__ import annotations

import atexit
import os
from collections import OrderedDict
from dataclasses import replace
from typing import TYPE_CHECKING

from wbmpc.core.errors import WbmpcError
from wbmpc.loop.planner_child import KEPT_PLANS, spawn_child, take_prestarted
from wbmpc.planning.cycle import PlanRequest, PlanResult, plan_cycle
from wbmpc.planning.values import Measurements, PlanState

if TYPE_CHECKING:
    from wbmpc.planning.planner import Planner

STARTUP_TIMEOUT = 300.0  # s: a new child's imports and planner set-up (slow on a busy machine)


class PlannerDiedError(WbmpcError):
    """The planner process exited or stopped answering.

    Attributes:
        reason: what was seen ("exited with code -9", "no answer within 30 s").
    """

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(f"the planner process {reason}")


class PlannerService:
    """What the run loop asks of a planner (see the module docstring)."""

    pipelined = False  # whether the loop's ticks run while it plans
    pid: int | None = None

    def __init__(self, command_period: float, planning_delay: float):
        self.command_period = command_period
        self.planning_delay = planning_delay

    def initial(self, teleop, measured: Measurements) -> PlanState:
        """The first plan (:meth:`Planner.initial`)."""
        raise NotImplementedError

    def submit(self, request: PlanRequest) -> None:
        """Start planning ``request``'s cycle."""
        raise NotImplementedError

    def ready(self, timeout: float = 0.0) -> bool:
        """Whether the answer to the last :meth:`submit` is there, waiting for it at most
        ``timeout`` s of wall time (0: not at all)."""
        return True

    def result(self) -> PlanResult:
        """The answer to the oldest submitted request not yet taken (waits for it)."""
        raise NotImplementedError

    def abandon(self) -> None:
        """Drop the answer to the oldest outstanding request when it arrives."""

    def restart(self) -> None:
        """Start a new planner after :class:`PlannerDiedError` (same configuration)."""

    def close(self) -> None:
        """End this run's use of the service."""


class InlinePlanner(PlannerService):
    """Plans in the caller's thread, at :meth:`submit`."""

    def __init__(self, planner: Planner):
        super().__init__(planner.command_period, planner.planning_delay)
        self.planner = planner
        self._answers: list[PlanResult] = []

    def initial(self, teleop, measured: Measurements) -> PlanState:
        self.planner.measure(measured)
        return self.planner.initial(teleop)

    def submit(self, request: PlanRequest) -> None:
        self._answers.append(plan_cycle(self.planner, request))

    def result(self) -> PlanResult:
        return self._answers.pop(0)


class ProcessPlanner(PlannerService):
    """Plans in a child process; see the module docstring.

    Args:
        timeout: wall time (s) an answer may take before the child is taken for hung.
        cpus: the cores the child may run on (None: the parent's); benchmarks give the
            loop and the planner a core each.
    """

    pipelined = True

    def __init__(self, timeout: float = 30.0, cpus: set[int] | None = None):
        super().__init__(0.0, 0.0)
        self.timeout = timeout
        self.cpus = cpus
        self._process = None
        self._conn = None
        self._configuration: tuple | None = None
        self._keys: OrderedDict[int, tuple[PlanState, int]] = OrderedDict()  # id -> (plan, key)
        self._outstanding = 0  # submitted, not yet answered
        self._discard = 0  # of those, answers to drop (abandoned)
        self._dead: str | None = None
        self._configuring = False  # a configure sent, its answer not yet read
        self._epoch = 0  # configurations sent; the child tags its answers with it

    # -- the child ----------------------------------------------------------------------
    @property
    def pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    def _start(self) -> None:
        """A new child, or the one a command line started early
        (:func:`~wbmpc.loop.planner_child.prestart`)."""
        self._process, parent = take_prestarted() or spawn_child()
        if self.cpus is not None:
            os.sched_setaffinity(self._process.pid, self.cpus)
        self._conn, self._dead = parent, None
        self._keys.clear()
        self._outstanding = self._discard = 0

    def _ask(self, *message, timeout: float | None = None):
        self._send(*message)
        return self._receive(timeout)

    def _send(self, *message) -> None:
        if self._dead is not None:
            return
        try:
            self._conn.send(message)
        except (OSError, EOFError, ValueError) as exc:
            self._dead = self._exit_reason(f"could not be reached ({exc})")

    def _receive(self, timeout: float | None = None):
        """The child's next answer for this configuration (answers left over from an
        earlier one, whose run ended in an error, are dropped), waiting at most
        ``timeout`` s (default :attr:`timeout`)."""
        timeout = self.timeout if timeout is None else timeout
        while self._dead is None:
            try:
                if not self._conn.poll(timeout):
                    self._dead = f"gave no answer within {timeout:g} s"
                    self._process.kill()
                    break
                epoch, *answer = self._conn.recv()
            except (OSError, EOFError) as exc:
                self._dead = self._exit_reason(f"could not be read ({exc})")
                break
            if epoch != self._epoch:
                continue
            if answer[0] == "error":
                _, error, text = answer
                raise error if error is not None else WbmpcError(text)
            return answer
        raise PlannerDiedError(self._dead)

    def _exit_reason(self, fallback: str) -> str:
        self._process.join(timeout=1.0)
        code = self._process.exitcode
        return f"exited with code {code}" if code is not None else fallback

    def configure(self, scenario, settings) -> None:
        """Build this run's planner in the child (started on first use). The child builds
        it while the loop builds its scene; :meth:`initial` waits for it."""
        if self._process is None or not self._process.is_alive() or self._dead is not None:
            self._stop_child()
            self._start()
        self._configuration = (scenario, settings)
        self._keys.clear()
        self._outstanding = self._discard = 0
        self._epoch += 1
        self._send("configure", self._epoch, scenario, settings)
        self._configuring = True

    def _configured(self) -> None:
        if self._configuring:
            self._configuring = False
            _, self.command_period, self.planning_delay = self._receive(STARTUP_TIMEOUT)

    def restart(self) -> None:
        self._stop_child()
        self._start()
        self._epoch += 1
        self._send("configure", self._epoch, *self._configuration)
        self._configuring = True
        self._configured()

    def _stop_child(self) -> None:
        if self._process is None:
            return
        if self._process.is_alive():
            try:
                self._conn.send(("close",))
            except (OSError, ValueError):
                pass
            self._process.join(timeout=2.0)
            if self._process.is_alive():
                self._process.kill()
                self._process.join(timeout=2.0)
        if self._conn is not None:  # None when the child failed before its pipe was kept
            self._conn.close()
        self._process = self._conn = None

    def shutdown(self) -> None:
        """End the child (at exit; a run only :meth:`close` s)."""
        self._stop_child()

    # -- the protocol -------------------------------------------------------------------
    def _remember(self, plan: PlanState | None, key: int | None) -> None:
        if plan is None or key is None:
            return
        self._keys[id(plan)] = (plan, key)
        while len(self._keys) > KEPT_PLANS:
            self._keys.popitem(last=False)

    def initial(self, teleop, measured: Measurements) -> PlanState:
        self._configured()
        _, key, state = self._ask("initial", teleop, measured, timeout=STARTUP_TIMEOUT)
        self._remember(state, key)
        return state

    def submit(self, request: PlanRequest) -> None:
        known = self._keys.get(id(request.state))
        key = known[1] if known is not None and known[0] is request.state else None
        if key is not None:  # in use: the last the child and this side forget (both LRU)
            self._keys.move_to_end(id(request.state))
        lean = replace(request, state=None) if key is not None else request
        self._outstanding += 1
        self._send("cycle", key, lean)

    def ready(self, timeout: float = 0.0) -> bool:
        if self._dead is not None:
            return True  # result() says so at once
        try:
            return self._discard == 0 and self._conn.poll(max(timeout, 0.0))
        except (OSError, EOFError):
            return True

    def abandon(self) -> None:
        self._discard += 1

    def result(self) -> PlanResult:
        while True:
            _, plan_key, stop_key, result = self._receive()
            self._outstanding -= 1
            if self._discard:
                self._discard -= 1
                continue
            self._remember(result.plan, plan_key)
            self._remember(result.stop, stop_key)
            return result

    def close(self) -> None:
        # answers still on their way belong to this run: wait for them, keep the child
        while self._outstanding and self._dead is None:
            try:
                self._receive()
            except PlannerDiedError:
                break
            self._outstanding -= 1
        self._outstanding = self._discard = 0
        self._keys.clear()


_SHARED: ProcessPlanner | None = None


def shared_process_planner(timeout: float = 30.0) -> ProcessPlanner:
    """This process's planner process, started on first use and ended at exit."""
    global _SHARED
    if _SHARED is None:
        _SHARED = ProcessPlanner(timeout)
        atexit.register(_SHARED.shutdown)
    _SHARED.timeout = timeout
    return _SHARED
