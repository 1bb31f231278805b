"""Did a run do its job? The verdict of ``summary.json`` (``job_ok``, ``job``) and the exit status.

A run that did not fall can still have failed at its job: a run in which every plan
after 1.95 s was rejected (787 of 800) used to end "no fall" with status 0. The verdict:

* with an ``[expect]`` table (a fault scenario): its :meth:`Expectation.check`;
* otherwise, failed when the run ended in a safety stop or release it did not ask for
  (``outcome`` other than "continue": a jam, a stale sensor, a stop after repeated
  rejections or a stop plan), or when more than ``FAILED_SHARE`` of its cycles had their
  plan rejected or abandoned.

``wbmpc run`` and ``wbmpc teleop`` end with the verdict's line and exit with
:data:`EXIT_FAILED_JOB` when it failed (1: the robot fell, 2: bad input).
"""

from __future__ import annotations

from wbmpc.reliability.faults import Expectation

FAILED_SHARE = 0.25  # of the cycles whose plan was rejected or abandoned: a failed run
EXIT_FELL = 1
EXIT_BAD_INPUT = 2
EXIT_FAILED_JOB = 3


def judge(summary: dict, expect: Expectation | None) -> dict:
    """``{"job_ok": bool, "job": one line}`` for a run's summary (see the module doc)."""
    if summary.get("fell"):
        return {"job_ok": False, "job": f"the robot fell ({summary.get('fall_reason', '')})"}
    if expect is not None:
        ok, why = expect.check(summary)
        return {"job_ok": ok, "job": f"[expect] {'met' if ok else 'not met'}: {why}"}
    problems = []
    outcome = summary.get("outcome", "continue")
    if outcome != "continue":
        said = summary.get("safety_events") or ["no safety event recorded"]
        problems.append(f"ended in a safety {outcome} it did not expect ({said[0]})")
    cycles = int(summary.get("cycles") or 0)
    bad = int(summary.get("plans_rejected", 0)) + int(summary.get("replans_abandoned", 0))
    if cycles and bad > FAILED_SHARE * cycles:
        problems.append(
            f"{bad} of {cycles} plans rejected or abandoned ({bad / cycles:.0%} > "
            f"{FAILED_SHARE:.0%})"
        )
    if problems:
        return {"job_ok": False, "job": "failed at its job: " + "; ".join(problems)}
    return {"job_ok": True, "job": "done"}


def exit_status(summary: dict) -> int:
    """0 done, :data:`EXIT_FELL`, or :data:`EXIT_FAILED_JOB` (the verdict failed)."""
    if summary.get("fell"):
        return EXIT_FELL
    return 0 if summary.get("job_ok", True) else EXIT_FAILED_JOB
