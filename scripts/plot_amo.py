#!/usr/bin/python3
"""AMO module fit (`mimicpool amo fit --out DIR`): DIR/fit.csv and DIR/ood.csv -> PNG (Debian's python3-matplotlib).

usage: scripts/plot_amo.py DIR [OUT.png]       (default DIR/amo_fit.png)

Top left: train and held-out MSE (rad^2, log scale) per epoch. The other panels: the module's output for the
left hip pitch, knee, ankle pitch and the waist pitch while one command (height, torso yaw, pitch, roll) is swept
and the other inputs stay at their training means; the training range is shaded.
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from csv_read import read_rows as read  # noqa: E402

JOINTS = ["left_hip_pitch_joint", "left_knee_joint", "left_ankle_pitch_joint", "waist_pitch_joint"]
COMMANDS = [("height_m", "base height command (m)"), ("torso_yaw", "torso yaw (rad)"),
            ("torso_pitch", "torso pitch (rad)"), ("torso_roll", "torso roll (rad)")]


def main():
    args = sys.argv[1:]
    if not args or args[0].startswith("-"):
        sys.exit(__doc__)
    run = args[0].rstrip("/")
    out = args[1] if len(args) > 1 else run + "/amo_fit.png"
    fit, ood = read(run + "/fit.csv"), read(run + "/ood.csv")
    missing = [j for j in JOINTS if j not in ood[0]]
    if missing:
        sys.exit(f"{run}/ood.csv: no column {', '.join(missing)}")

    fig, axes = plt.subplots(1, 5, figsize=(22, 4))
    epochs = [int(r["epoch"]) for r in fit]
    for name in ["train_loss", "val_loss"]:
        axes[0].plot(epochs, [float(r[name]) for r in fit], label=name)
    axes[0].set_yscale("log")
    axes[0].set_xlabel("epoch")
    axes[0].set_title("MSE (rad$^2$)", fontsize=10)
    axes[0].legend(fontsize=8)
    for ax, (command, label) in zip(axes[1:], COMMANDS):
        rows = [r for r in ood if r["command"] == command]
        x = [float(r["value"]) for r in rows]
        inside = [v for v, r in zip(x, rows) if r["in_range"] == "1"]
        if inside:
            ax.axvspan(min(inside), max(inside), color="0.9", label="training range")
        for j in JOINTS:
            ax.plot(x, [float(r[j]) for r in rows], label=j.replace("_joint", ""))
        ax.set_xlabel(label)
        ax.set_title("module output (rad)", fontsize=10)
        ax.legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    print("wrote", out)


if __name__ == "__main__":
    main()
