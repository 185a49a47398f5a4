#!/usr/bin/python3
"""Learning curves of a mimicpool run: metrics.csv -> PNG (Debian's python3-matplotlib).

usage: scripts/plot_metrics.py RUN_DIR [OUT.png] [--label NAME]
       scripts/plot_metrics.py --compare OUT.png [--metrics COL,COL,...] [--x steps] RUN_DIR RUN_DIR...
           (runs against wall-clock minutes, or with --x steps against env steps, for runs that shared the
           cores or ran on another day; default columns mean_episode_length,mean_reward)
"""
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from csv_read import read_rows as read_csv_rows  # noqa: E402


def read_rows(run):
    return read_csv_rows(run + "/metrics.csv")


def compare(out, runs, names=("mean_episode_length", "mean_reward"), x="minutes"):
    """Learning at equal wall-clock time: each run's curves against its training minutes (collect + learn), or
    against its env steps (x = "steps")."""
    titles = {"mean_episode_length": "mean episode length (steps, last 200 episodes)",
              "mean_reward": "mean reward per step",
              "learning_rate": "PPO learning rate (the rate the update used)",
              "kl": "PPO KL (per minibatch, or of the whole update)"}
    cols = len(names) if len(names) <= 2 else 2
    grid_rows = (len(names) + cols - 1) // cols
    fig, axes = plt.subplots(grid_rows, cols, figsize=(6 * cols, 4 * grid_rows), squeeze=False)
    axes = axes.flatten()
    for run in runs:
        rows = read_rows(run.rstrip("/"))
        minutes, t = [], 0.0
        for r in rows:
            t += float(r["collect_s"]) + float(r["learn_s"])
            minutes.append(float(r["env_steps"]) / 1e6 if x == "steps" else t / 60)
        for ax, name in zip(axes, names):
            if name not in rows[0]:
                sys.exit(f"{run}/metrics.csv: no column {name}")
            ax.plot(minutes, [float(r[name]) if r[name] != "nan" else math.nan for r in rows], label=run.rstrip("/").split("/")[-1])
    for ax, name in zip(axes, names):
        ax.set_title(titles.get(name, name), fontsize=10)
        if name in ("learning_rate", "kl"):
            ax.set_yscale("log")  # these span decades
        ax.set_xlabel("env steps (M)" if x == "steps" else "training wall-clock minutes")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print("wrote", out)


def main():
    if len(sys.argv) > 3 and sys.argv[1] == "--compare":
        out, rest, names, x = sys.argv[2], sys.argv[3:], ("mean_episode_length", "mean_reward"), "minutes"
        while len(rest) > 1 and rest[0] in ("--metrics", "--x"):
            if rest[0] == "--metrics":
                names = rest[1].split(",")
            elif rest[1] in ("minutes", "steps"):
                x = rest[1]
            else:
                sys.exit("--x: expected minutes or steps, got " + rest[1])
            rest = rest[2:]
        if not rest:
            sys.exit(__doc__)
        return compare(out, rest, names, x)
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if not args:
        sys.exit(__doc__)
    run = args[0].rstrip("/")
    out = args[1] if len(args) > 1 else run + "/learning_curve.png"
    rows = read_rows(run)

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
