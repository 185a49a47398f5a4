#!/usr/bin/python3
"""One retargeted clip before/after the contact cleanup: `motion retarget --trace DIR` CSVs -> PNG.

usage: scripts/plot_retarget.py CLEANED.csv PLAIN.csv OUT.png [--foot 0|1] [--points left_ankle,left_hand]
  CLEANED.csv: the trace of a normal run; PLAIN.csv: the same clip with --no-contacts.
Panels: the foot's lowest point (m) with the stance phases shaded, the foot's horizontal speed (m/s)
against the scaled human's, and human vs G1 key points (height, m) after the cleanup.
"""
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from csv_read import read_columns as read  # noqa: E402


def speed(xs, ys, t):
    out = []
    for i in range(len(t)):
        a, b = max(0, i - 1), min(len(t) - 1, i + 1)
        out.append(math.hypot(xs[b] - xs[a], ys[b] - ys[a]) / (t[b] - t[a]))
    return out


def main(argv):
    args = [a for a in argv if not a.startswith("--")]
    opts = dict(zip(argv[::1], argv[1::1]))
    if len(args) < 3:
        sys.exit(__doc__)
    foot = int(opts.get("--foot", "0"))
    points = opts.get("--points", "left_ankle,left_hand,left_knee").split(",")
    args = [a for a in args if a not in (opts.get("--foot"), opts.get("--points"))]
    clean, plain, out = read(args[0]), read(args[1]), args[2]
    t = clean["t_s"]
    f = f"foot{foot}"
    fig, axes = plt.subplots(3, 1, figsize=(11, 9), sharex=True)
    stance = clean[f + "_stance"]
    for ax in axes:
        i = 0
        while i < len(t):
            if stance[i] > 0.5:
                j = i
                while j + 1 < len(t) and stance[j + 1] > 0.5:
                    j += 1
                ax.axvspan(t[i], t[j], color="0.9", lw=0)
                i = j
            i += 1
    ax = axes[0]
    ax.plot(plain["t_s"], plain[f + "_robot_lowest_z"], label="plain IK (--no-contacts)", color="tab:red", lw=1)
    ax.plot(t, clean[f + "_robot_lowest_z"], label="with contact cleanup", color="tab:blue", lw=1.5)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("lowest foot point (m)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{args[0].split('/')[-1][:-4]}: foot {foot} (grey: stance detected from the human foot)")
    ax = axes[1]
    ax.plot(t, clean[f + "_human_speed"], label="scaled human ankle-toe midpoint", color="0.4", lw=1)
    ax.plot(plain["t_s"], speed(plain[f + "_robot_x"], plain[f + "_robot_y"], plain["t_s"]), label="G1, plain IK",
            color="tab:red", lw=1)
    ax.plot(t, speed(clean[f + "_robot_x"], clean[f + "_robot_y"], t), label="G1, with cleanup", color="tab:blue", lw=1.5)
    ax.set_ylabel("horizontal foot speed (m/s)")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[2]
    for p, c in zip(points, ["tab:green", "tab:purple", "tab:orange", "tab:brown"]):
        ax.plot(t, clean[p + "_human_z"], color=c, lw=1, ls="--", label=f"{p} human (scaled)")
        ax.plot(t, clean[p + "_robot_z"], color=c, lw=1.5, label=f"{p} G1")
    ax.set_ylabel("height (m)")
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
