#!/usr/bin/python3
"""A teleoperation session of `mimicpool serve` (scripts/teleop_session.sh): trace CSV + summary JSON -> PNG.

usage: scripts/plot_session.py TRACE.csv SUMMARY.json OUT.png
    Top: the body error against the streamed reference over the session (local: the reference pose at the
    robot's position and heading), each fall marked. Bottom: the mean joint error. The title gives the falls per
    10 minutes and the mean body error.
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from csv_read import read_rows  # noqa: E402


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    trace, summary_path, out = sys.argv[1:]
    rows = read_rows(trace)
    t = {}
    for key in ("time_s", "body_error_m", "fallen", "joint_error_rad"):
        if key not in rows[0]:
            sys.exit(f"{trace}: no column '{key}' (a trace of mimicpool serve --trace)")
        t[key] = [float(r[key]) for r in rows]
    try:
        with open(summary_path) as f:
            summary = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"{summary_path}: {e}")
    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    a.plot(t["time_s"], [1000 * e for e in t["body_error_m"]], lw=0.7)
    down = [0.0] + t["fallen"]  # 1 while the robot is down: a fall is where it goes 0 -> 1
    for k, time in enumerate(t["time_s"]):
        if down[k + 1] and not down[k]:
            a.axvline(time, color="red", lw=1)
    a.set_ylabel("body error (mm)")
    a.set_title(f"{summary.get('falls', 0)} falls ({summary.get('falls_per_10_min', 0):.2f} per 10 min), "
                f"mean body error {1000 * summary.get('mean_body_error_m', 0):.1f} mm over "
                f"{summary.get('sim_time_s', 0):.0f} s")
    b.plot(t["time_s"], t["joint_error_rad"], lw=0.7)
    b.set_ylabel("joint error (rad)")
    b.set_xlabel("session time (s)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
