#!/usr/bin/python3
"""Held-out learning curves (scripts/heldout_curve.sh): success and E_mpjpe against training minutes.

usage: scripts/plot_heldout.py OUT.png RUN_DIR[:LABEL] ... [--split test] [--x minutes|iteration]
"""
import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from csv_read import read_columns  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("runs", nargs="+", help="RUN_DIR or RUN_DIR:LABEL")
    ap.add_argument("--split", default="test")
    ap.add_argument("--x", choices=["minutes", "iteration"], default="minutes")
    a = ap.parse_args()
    fig, (s, e) = plt.subplots(1, 2, figsize=(11, 4))
    for spec in a.runs:
        run, _, label = spec.partition(":")
        c = read_columns(f"{run}/heldout_{a.split}.csv")
        x = c["train_minutes"] if a.x == "minutes" else c["iteration"]
        s.plot(x, [100 * v for v in c["success_rate"]], marker="o", label=label or run)
        e.plot(x, c["e_mpjpe_mm"], marker="o", label=label or run)
    s.set_ylabel(f"success on the {a.split} split (%)")
    e.set_ylabel("E_mpjpe (mm)")
    for ax in (s, e):
        ax.set_xlabel("training minutes (collect + update)" if a.x == "minutes" else "iteration")
        ax.grid(alpha=0.3)
    s.legend()
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)


if __name__ == "__main__":
    main()
