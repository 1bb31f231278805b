"""The planner's child process: starting it, early if asked, and its loop.

:class:`~wbmpc.loop.planner_service.ProcessPlanner` talks to one child over a pipe. This
module holds what needs none of the planning code in the parent: :func:`spawn_child`
starts a fresh (*spawned*) interpreter running :func:`serve`, which imports the planner
itself. So a command line that knows it will plan in a process can :func:`prestart` the
child before its own imports of MuJoCo, Pinocchio and the planner: the child's imports
and the loop's then run side by side instead of one after the other (the first tick
comes that much sooner), and the first :class:`ProcessPlanner` to start a child takes
this one (:func:`take_prestarted`). SI units: s.
"""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import signal
import traceback
from collections import OrderedDict
from dataclasses import replace
from multiprocessing.connection import Connection

from wbmpc.core.errors import WbmpcError

#: Plans each side keeps by key, least recently used first out: the loop refers to the
#: one it executes (refreshed at every cycle that plans from it, however many plans
#: after it were abandoned or rejected) and the last two or three answers.
KEPT_PLANS = 8

_PRESTARTED: tuple[mp.process.BaseProcess, Connection] | None = None


def spawn_child() -> tuple[mp.process.BaseProcess, Connection]:
    """A new child running :func:`serve`, and the parent's end of its pipe."""
    context = mp.get_context("spawn")
    parent, child = context.Pipe(duplex=True)
    process = context.Process(target=serve, args=(child,), name="wbmpc-planner", daemon=True)
    process.start()
    child.close()
    return process, parent


def prestart() -> None:
    """Start the child now, for the first :class:`ProcessPlanner` that needs one (once)."""
    global _PRESTARTED
    if _PRESTARTED is None:
        _PRESTARTED = spawn_child()


def prestarted() -> mp.process.BaseProcess | None:
    """The child :func:`prestart` started and no planner took yet (alive or not)."""
    return _PRESTARTED[0] if _PRESTARTED is not None else None


def take_prestarted() -> tuple[mp.process.BaseProcess, Connection] | None:
    """The child :func:`prestart` started, if it is still alive (then it is handed over
    once), else None."""
    global _PRESTARTED
    early, _PRESTARTED = _PRESTARTED, None
    if early is not None and not early[0].is_alive():
        early[1].close()
        return None
    return early


def serve(conn: Connection) -> None:
    """The child's loop: configure, initial, cycle, close (see ProcessPlanner)."""
    # The planner's stack now, while the loop imports and builds its scene (build_planner
    # imports it only when called, so that the loop's own process never does)
    import wbmpc.planning.hands
    import wbmpc.planning.planner  # noqa: F401
    from wbmpc.core.memory import freeze_heap, steady_allocator
    from wbmpc.loop.planner_setup import build_planner
    from wbmpc.planning.cycle import lean_state, plan_cycle

    # Ctrl-C reaches the whole process group: the session stops at its next cycle and
    # ends this child then (a live session's second Ctrl-C ends the loop, and so the pipe)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    steady_allocator()
    planner = None
    plans: OrderedDict = OrderedDict()  # key -> PlanState
    counter, epoch = 0, 0

    def keep(plan) -> int | None:
        nonlocal counter
        if plan is None:
            return None
        counter += 1
        plans[counter] = plan
        while len(plans) > KEPT_PLANS:
            plans.popitem(last=False)
        return counter

    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return  # the loop is gone
        kind = message[0]
        try:
            if kind == "close":
                return
            if kind == "configure":
                gc.unfreeze()  # the last run's set-up: collected with the planner it built
                epoch, planner = message[1], None
                plans.clear()
                planner = build_planner(*message[2:])
                freeze_heap()  # no full collection traverses the set-up again (as the loop)
                conn.send((epoch, "ok", planner.command_period, planner.planning_delay))
            elif kind == "initial":
                _, teleop, measured = message
                planner.measure(measured)
                state = planner.initial(teleop)
                key = keep(state)
                conn.send((epoch, "state", key, lean_state(state)))
            elif kind == "cycle":
                _, key, request = message
                if key is not None:
                    if key not in plans:
                        raise WbmpcError(f"planner process: plan {key} is no longer kept")
                    plans.move_to_end(key)  # the plan the loop executes is kept while it does
                    request = replace(request, state=plans[key])
                result = plan_cycle(planner, request)
                plan_key = keep(result.plan) if result.accepted else key
                if plan_key is None:  # a state the loop sent whole (after a restart)
                    plan_key = keep(result.plan)
                conn.send((epoch, "result", plan_key, keep(result.stop), result.lean()))
            else:
                raise WbmpcError(f"planner process: unknown message {kind!r}")
        except Exception as exc:
            text = "".join(traceback.format_exception_only(type(exc), exc)).strip()
            try:
                conn.send((epoch, "error", exc, text))
            except Exception:  # an exception that does not pickle: its text
                conn.send((epoch, "error", None, f"{text} (in the planner process {os.getpid()})"))
