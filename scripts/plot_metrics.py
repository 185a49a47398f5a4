#!/usr/bin/python3
"""Learning curves of a mimicpool run: metrics.csv -> PNG (Debian's python3-matplotlib).

usage: scripts/plot_metrics.py RUN_DIR [OUT.png] [--label NAME]
"""
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if not args:
        sys.exit(__doc__)
    run = args[0].rstrip("/")
    out = args[1] if len(args) > 1 else run + "/learning_curve.png"
    try:
        with open(run + "/metrics.csv") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        sys.exit(f"{run}/metrics.csv: {e.strerror}")
    if not rows:
        sys.exit(f"{run}/metrics.csv: no rows yet")

    def col(name):
        return [float(r[name]) if r[name] not in ("", "nan") else math.nan for r in rows]

    steps = [s / 1e6 for s in col("env_steps")]
    panels = [
        ("mean episode length (steps, last 200 episodes)", ["mean_episode_length"]),
        ("tracking terms per episode", ["rew/joint_pos", "rew/root_pose", "rew/root_vel", "rew/key_body"]),
        ("mean reward per step", ["mean_reward"]),
        ("episode end reasons (share)", ["term/time_out", "term/height", "term/key_body", "term/orientation", "term/torso_contact"]),
    ]
    fig, axes = plt.subplots(2, 2, figsize=(12, 7))
    for ax, (title, names) in zip(axes.flat, panels):
        for n in names:
            if n in rows[0]:
                ax.plot(steps, col(n), label=n.split("/")[-1])
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("env steps (millions)")
        ax.grid(alpha=0.3)
        if len(names) > 1:
            ax.legend(fontsize=8)
    fig.suptitle(run, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print("wrote", out)


if __name__ == "__main__":
    main()
