#!/usr/bin/env python3
"""Where an env step's instructions go: a callgrind profile of `mimicpool bench env` (scripts/profile_env.sh)
read into the stages of MuJoCo's mj_step and the task's own code, as a markdown table.

Usage: callgrind_table.py CALLGRIND_OUT ENV_STEPS
ENV_STEPS: the env-steps the profile covers (envs x steps, warm-up included), for instructions per env-step.
Debian's libmujoco has no symbols for its static functions; the three that matter are named by what they
call (the broad phase sorts and calls mju_eig3, the narrow phase calls mj_addContact, the primal solver is
the costly callee of mj_fwdConstraint)."""
import re
import subprocess
import sys

LINE = re.compile(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+([*>])\s+(.*)$")


def name_of(text):
    text = re.sub(r"\s\[[^\]]*\]$", "", text)          # object file
    text = re.sub(r"\s\([\d,]+x\)$", "", text)          # call count
    text = text.split(":", 1)[1] if ":" in text else text
    return re.sub(r"\(.*$", "", text) if not text.startswith("0x") else text


def read_tree(path):
    out = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--tree=calling", "--threshold=100", path],
                         capture_output=True, text=True, check=True).stdout
    incl, callees, cur = {}, {}, None
    for line in out.splitlines():
        m = LINE.match(line)
        if not m:
            continue
        cost, kind, fn = int(m.group(1).replace(",", "")), m.group(2), name_of(m.group(3))
        if kind == "*":
            cur = fn
            incl[fn] = max(incl.get(fn, 0), cost)
            callees.setdefault(fn, {})
        elif cur is not None:
            callees[cur][fn] = callees[cur].get(fn, 0) + cost
    return incl, callees


def read_self(path, top):
    out = subprocess.run(["callgrind_annotate", "--threshold=100", path], capture_output=True, text=True,
                         check=True).stdout
    rows = []
    for line in out.splitlines():
        m = re.match(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(\S.*)$", line)
        if m and "PROGRAM TOTALS" not in line:
            rows.append((int(m.group(1).replace(",", "")), name_of(m.group(2))))
    return rows[:top]


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    incl, callees = read_tree(sys.argv[1])
    env_steps = int(sys.argv[2])
    total = incl.get("mimicpool::EnvPool::Step")
    if not total:
        sys.exit(sys.argv[1] + ": no mimicpool::EnvPool::Step in the profile (was it collected with "
                 "--toggle-collect='mimicpool::EnvPool::Step*'?)")
    kid = lambda parent, fn: callees.get(parent, {}).get(fn, 0)

    def child_calling(parent, marker):
        for fn, cost in sorted(callees.get(parent, {}).items(), key=lambda kv: -kv[1]):
            if marker in callees.get(fn, {}):
                return cost
        return 0

    coll = "mj_collision"
    broad = child_calling(coll, "qsort_r")
    narrow = child_calling(coll, "mj_addContact")
    solver_fns = sorted(callees.get("mj_fwdConstraint", {}).items(), key=lambda kv: -kv[1])
    solver = solver_fns[0][1] if solver_fns else 0
    solver_name = solver_fns[0][0] if solver_fns else ""
    chol_update = kid(solver_name, "mju_cholUpdate")
    step = incl.get("mj_step", 0)
    rows = [
        ("mj_step (MuJoCo, every substep)", step, 0),
        ("position: kinematics (mj_kinematics, mj_comPos)", kid("mj_fwdPosition", "mj_kinematics") +
         kid("mj_fwdPosition", "mj_comPos"), 1),
        ("position: mass matrix and its factor (mj_crb, mj_factorM)", kid("mj_fwdPosition", "mj_crb") +
         kid("mj_fwdPosition", "mj_factorM"), 1),
        ("collision: broad phase (bounding boxes, sort)", broad, 1),
        ("collision: narrow phase (geom pairs, contacts)", narrow, 1),
        ("collision: the rest of mj_collision", incl.get(coll, 0) - broad - narrow, 1),
        ("constraint construction (mj_makeConstraint, mj_transmission)", kid("mj_fwdPosition", "mj_makeConstraint") +
         kid("mj_fwdPosition", "mj_transmission") + kid("mj_fwdPosition", "mj_projectConstraint"), 1),
        ("velocity (mj_fwdVelocity: mj_comVel, mj_passive, mj_rne)", incl.get("mj_fwdVelocity", 0), 1),
        ("actuation and acceleration (mj_fwdActuation, mj_fwdAcceleration)",
         incl.get("mj_fwdActuation", 0) + incl.get("mj_fwdAcceleration", 0), 1),
        ("constraint solver (mj_fwdConstraint)", incl.get("mj_fwdConstraint", 0), 1),
        ("  of which the Hessian's rank-one updates (mju_cholUpdate)", chol_update, 2),
        ("integration (mj_Euler: damping-implicit factor, positions)", incl.get("mj_Euler", 0), 1),
        ("our code outside mj_step (PD, kinematics after the step, observations, rewards, resets)", total - step, 0),
        ("  observations (TrackingEnv::WriteObservations)", incl.get("mimicpool::TrackingEnv::WriteObservations", 0), 2),
        ("  kinematics after the step (mj_kinematics in RobotSim::Step)", kid("mimicpool::RobotSim::Step",
                                                                           "mj_kinematics"), 2),
        ("  episode starts (TrackingEnv::StartEpisode)", incl.get("mimicpool::TrackingEnv::StartEpisode", 0), 2),
        ("  reference query (TrackingEnv::ReadReference)", incl.get("mimicpool::TrackingEnv::ReadReference", 0), 2),
    ]
    print(f"| part of the env step | instructions per env-step | share |\n|---|---|---|")
    print(f"| env step (EnvPool::Step) | {total / env_steps:,.0f} | 100% |")
    for label, cost, depth in rows:
        print(f"| {label} | {cost / env_steps:,.0f} | {100 * cost / total:.1f}% |")
    print("\nthe five functions with the most instructions of their own:\n\n| function | share of the env step |\n"
          "|---|---|")
    for cost, fn in read_self(sys.argv[1], 5):
        print(f"| {fn} | {100 * cost / total:.1f}% |")


if __name__ == "__main__":
    main()
