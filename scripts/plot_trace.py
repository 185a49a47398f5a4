#!/usr/bin/python3
"""Per-step traces of `mimicpool play --trace`: CSV -> PNG (Debian's python3-matplotlib).

usage: scripts/plot_trace.py OUT.png TRACE.csv [TRACE.csv ...] [--label NAME ...]
    Three panels against time: the mean body error (H2O fails a clip at 0.5 m), the reference's lead over the
    robot in the reference's heading frame (forward, left), and each foot's sole height, the robot's solid and
    the reference's dashed (the first trace's reference only: every trace of one clip plays the same one).
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from csv_read import read_columns  # noqa: E402


def read(path):
    t = read_columns(path)
    for col in ("time_s", "body_error_m", "lag_forward_m", "lag_left_m"):
        if col not in t:
            sys.exit(f"{path}: no column {col} (a clip's trace from mimicpool play --trace)")
    return t


def main(argv):
    labels, files = [], []
    i = 0
    while i < len(argv):
        if argv[i] == "--label":
            if i + 1 >= len(argv):
                sys.exit("--label needs a name")
            labels.append(argv[i + 1])
            i += 2
        else:
            files.append(argv[i])
            i += 1
    if len(files) < 2:
        sys.exit(__doc__)
    out, traces = files[0], files[1:]
    if labels and len(labels) != len(traces):
        sys.exit(f"{len(labels)} labels for {len(traces)} traces")
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for k, path in enumerate(traces):
        t = read(path)
        name = labels[k] if labels else path
        color = f"C{k}"
        axes[0].plot(t["time_s"], t["body_error_m"], color=color, label=name)
        axes[1].plot(t["time_s"], t["lag_forward_m"], color=color, label=name + ": forward")
        axes[1].plot(t["time_s"], t["lag_left_m"], color=color, linestyle=":", label=name + ": left")
        soles = [c for c in t if c.startswith("robot_sole_z_m:")]
        for j, col in enumerate(soles):
            foot = col.split(":", 1)[1]
            axes[2].plot(t["time_s"], t[col], color=color, alpha=1.0 if j == 0 else 0.5, label=f"{name}: {foot}")
            if k == 0:
                axes[2].plot(t["time_s"], t["ref_sole_z_m:" + foot], color="k", linestyle="--",
                             alpha=1.0 if j == 0 else 0.5, label=f"reference: {foot}")
    axes[0].axhline(0.5, color="r", linewidth=0.8)
    axes[0].set_title("mean body-position error (m; H2O's criterion fails at 0.5)", fontsize=10)
    axes[1].set_title("the reference's lead over the robot (m, the reference's heading frame)", fontsize=10)
    axes[2].set_title("sole heights above the floor (m)", fontsize=10)
    axes[2].set_xlabel("time in the clip (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print("wrote", out)


if __name__ == "__main__":
    main(sys.argv[1:])
