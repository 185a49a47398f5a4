#!/usr/bin/python3
"""Per-content tables of `mimicpool eval` and `mimicpool clean` results (scripts/run_mocap.sh).

  scripts/mocap_tables.py [--group REGEX] [--clean REPORT.csv] EVAL.csv...

A clip's content is the first group of REGEX matched against its name (default: Bandai's
"dataset-2_<content>_<style>_<take>"); clips it does not match are "other". For each eval.csv: clips, success,
E_mpjpe and E_g-mpjpe (means over the clips, weighted by the frames played, as eval's own "all" row), and the
mean time of failure of the failed clips; then one line per eval comparing success by content. With --clean:
what the filter kept and dropped per content, and where the dropped clips failed. Markdown on stdout.
"""
import argparse
import os
import re
import sys

from csv_read import read_rows


def content_of(pattern, name):
    m = pattern.search(name)
    return m.group(1) if m and m.groups() else "other"


def need(row, key, path):
    if key not in row:
        sys.exit(f"mocap_tables.py: {path}: no column '{key}' (expected the CSV of mimicpool eval or clean)")
    return row[key]


def summarize(rows, path):
    frames = sum(float(need(r, "frames", path)) for r in rows)
    ok = [r for r in rows if int(need(r, "success", path)) == 1]
    failed = [r for r in rows if int(r["success"]) != 1]
    wmean = lambda key: sum(float(r[key]) * float(r["frames"]) for r in rows) / frames if frames else float("nan")
    fail_t = sum(float(r["fail_time_s"]) for r in failed) / len(failed) if failed else None
    return {"clips": len(rows), "ok": len(ok), "e_mpjpe": wmean("e_mpjpe_mm"), "e_g_mpjpe": wmean("e_g_mpjpe_mm"),
            "fail_t": fail_t}


def grouped(path, pattern):
    """The CSV's rows, and the rows by content."""
    rows = read_rows(path)
    groups = {}
    for r in rows:
        groups.setdefault(content_of(pattern, need(r, "clip", path)), []).append(r)
    return rows, groups


def eval_table(path, pattern):
    rows, groups = grouped(path, pattern)
    print(f"\n### {os.path.basename(os.path.dirname(os.path.abspath(path)))} ({path})\n")
    print("| content | clips | success | E_mpjpe (mm) | E_g-mpjpe (mm) | failed clips fail at (mean s) |")
    print("|---|---|---|---|---|---|")
    for name in sorted(groups) + ["**all**"]:
        s = summarize(rows if name == "**all**" else groups[name], path)
        t = "" if s["fail_t"] is None else f"{s['fail_t']:.2f}"
        print(f"| {name} | {s['clips']} | {100 * s['ok'] / s['clips']:.1f}% ({s['ok']}/{s['clips']}) | "
              f"{s['e_mpjpe']:.1f} | {s['e_g_mpjpe']:.1f} | {t} |")
    return {name: summarize(g, path) for name, g in groups.items()}, summarize(rows, path)


def clean_table(path, pattern):
    rows, groups = grouped(path, pattern)
    print(f"\n### clean ({path})\n")
    print("| content | clips | kept | dropped | dropped: fail at (s) |")
    print("|---|---|---|---|---|")
    total_kept = 0
    for name in sorted(groups):
        g = groups[name]
        kept = [r for r in g if need(r, "verdict", path) == "kept"]
        dropped = [r for r in g if r["verdict"] != "kept"]
        total_kept += len(kept)
        times = ", ".join(f"{float(r['fail_time_s']):.1f}" for r in dropped)
        print(f"| {name} | {len(g)} | {len(kept)} | {len(dropped)} | {times} |")
    print(f"| **all** | {len(rows)} | {total_kept} | {len(rows) - total_kept} | |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--group", default=r"^dataset-[0-9]+_([a-z-]+)_", help="regex; its first group is the content")
    ap.add_argument("--clean", help="clean's report.csv")
    ap.add_argument("evals", nargs="*", help="eval.csv files")
    a = ap.parse_args()
    try:
        pattern = re.compile(a.group)
    except re.error as e:
        sys.exit(f"mocap_tables.py: --group '{a.group}': {e}")
    if a.clean:
        clean_table(a.clean, pattern)
    results = [(p, *eval_table(p, pattern)) for p in a.evals]
    if len(results) > 1:
        names = sorted({n for _, by, _ in results for n in by})
        print("\n### success by content\n")
        print("| eval | " + " | ".join(names) + " | all |")
        print("|---|" + "---|" * (len(names) + 1))
        for p, by, total in results:
            label = os.path.basename(os.path.dirname(os.path.abspath(p)))
            cells = [f"{by[n]['ok']}/{by[n]['clips']}" if n in by else "" for n in names]
            print(f"| {label} | " + " | ".join(cells) + f" | {100 * total['ok'] / total['clips']:.1f}% |")


if __name__ == "__main__":
    main()
