"""``wbmpc plan SCENARIO``: the planning layers of a scenario, no physics."""

from __future__ import annotations

import argparse
import sys


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "plan",
        help="run a scenario's planning layers (object + torso, no physics)",
        description="Writes DIR/plan.json and DIR/footsteps.png. Exit status: 0 done, "
        "2 bad scenario (file, field and what was expected on stderr), 3 torso layer failed "
        "(the plan is still written, with the error in plan.json), 4 with --ik: a plan was "
        'rejected or the loop could not run (reasons in plan.json\'s "ik" section).',
    )
    p.add_argument(
        "scenario",
        help="a shipped scenario's name (wbmpc scenarios lists them) or a scenario TOML file "
        "(see docs/scenarios.md)",
    )
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument(
        "--torso",
        choices=("lq", "qp", "none"),
        default="qp",
        help="torso layer tracking the plan: QP, LQ preview baseline, or none (default qp)",
    )
    p.add_argument(
        "--ik",
        action="store_true",
        help="also run the full replanning loop kinematically (object, torso QP, whole-body "
        "IK every 150 ms) and add joint-space checks to plan.json (see wbmpc.scenario.plan_ik)",
    )
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from wbmpc.scenario.shipped import find_scenario

    args.scenario = str(find_scenario(args.scenario))
    from wbmpc.scenario.plan_report import write_plan

    doc = write_plan(args.scenario, args.out, args.torso)
    s = doc["summary"]
    print(
        f"{doc['scenario']}: {s['steps']} footsteps, all valid: {s['all_steps_valid']}, "
        f"at rest at {s['rest_time']:.2f} s -> {args.out}/plan.json, {args.out}/footsteps.png"
    )
    t = doc["torso"]
    if t is not None and "error" in t:
        print(f"wbmpc plan: torso layer ({t['method']}) failed: {t['error']}", file=sys.stderr)
        return 3
    if t is not None:
        print(
            f"torso ({t['method']}): ZMP RMS error {t['zmp_rms_error'] * 1e3:.1f} mm, "
            f"max support violation {t['max_support_violation'] * 1e3:+.1f} mm, "
            f"max torso-bound violation {t['max_torso_violation'] * 1e3:+.1f} mm"
        )
    if args.ik:
        from wbmpc.scenario.plan_ik import ik_summary_line, write_ik_checks

        ik = write_ik_checks(args.scenario, args.out, doc)["ik"]
        line, ok = ik_summary_line(ik)
        print(line, file=sys.stdout if ok else sys.stderr)
        if not ok:
            return 4
    return 0
