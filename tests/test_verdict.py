"""The run's verdict (wbmpc.reliability.verdict): done, fell, or failed at its job."""

from __future__ import annotations

from wbmpc.reliability.faults import Expectation
from wbmpc.reliability.verdict import EXIT_FAILED_JOB, EXIT_FELL, exit_status, judge

GOOD = {"fell": False, "outcome": "continue", "cycles": 800, "plans_rejected": 3,
        "replans_abandoned": 0, "object_displacement_m": 0.5}  # fmt: skip


def test_a_run_that_kept_planning_is_done():
    verdict = judge(GOOD, None)
    assert verdict == {"job_ok": True, "job": "done"}
    assert exit_status({**GOOD, **verdict}) == 0


def test_most_plans_rejected_is_a_failed_job_though_the_robot_stood():
    s = {**GOOD, "plans_rejected": 787}
    verdict = judge(s, None)
    assert not verdict["job_ok"] and "787 of 800 plans rejected or abandoned (98%" in verdict["job"]
    assert exit_status({**s, **verdict}) == EXIT_FAILED_JOB
    shared = {**GOOD, "plans_rejected": 150, "replans_abandoned": 60}  # 26 % together
    assert not judge(shared, None)["job_ok"]
    assert judge({**GOOD, "plans_rejected": 199}, None)["job_ok"]  # 24.9 %


def test_an_unexpected_safety_stop_is_a_failed_job_an_expected_one_is_not():
    stopped = {**GOOD, "outcome": "release", "safety_events": ["3.20 s: jam: ..."]}
    verdict = judge(stopped, None)
    assert not verdict["job_ok"]
    assert "safety release it did not expect (3.20 s: jam: ...)" in verdict["job"]
    expected = judge(stopped, Expectation(outcome="release"))
    assert expected == {"job_ok": True, "job": "[expect] met: outcome release as expected"}
    missed = judge(stopped, Expectation(outcome="release", min_object_displacement=0.8))
    assert not missed["job_ok"] and "[expect] not met: object moved 0.5 m < 0.8" in missed["job"]


def test_a_fall_is_status_one_whatever_else():
    fell = {**GOOD, "fell": True, "fall_reason": "base at 0.3 m"}
    verdict = judge(fell, Expectation())
    assert verdict == {"job_ok": False, "job": "the robot fell (base at 0.3 m)"}
    assert exit_status({**fell, **verdict}) == EXIT_FELL


def test_the_expectation_checks_detection_and_motion_after_the_faults():
    e = Expectation(outcome="stop", detect_within=0.5, min_object_displacement_after_faults=0.1)
    s = {**GOOD, "outcome": "stop", "detect_latency_s": 0.2,
         "object_displacement_after_faults_m": 0.14}  # fmt: skip
    assert e.check(s)[0]
    ok, why = e.check({**s, "detect_latency_s": 0.7})
    assert not ok and "fault detected after 0.700 s, expected within 0.5 s" in why
    ok, why = e.check({**s, "detect_latency_s": None})
    assert not ok and "fault not detected" in why
    ok, why = e.check({**s, "object_displacement_after_faults_m": 0.02})
    assert not ok and "object moved 0.02 m after the faults < 0.1" in why
