#!/usr/bin/env python3
"""Where an update's time goes: self time per operator of a Chrome trace written by
`mimicpool bench train --profile TRACE.json` (LibTorch's profiler). Self time is an operator's duration
less that of the operators it called (nested events of the same thread), so the rows add up to the
profiled time. Usage: trace_summary.py TRACE.json [ROWS]"""
import collections
import json
import sys


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    path, rows = sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 25
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"{path}: cannot read the trace ({e})")
    events = data["traceEvents"] if isinstance(data, dict) else data
    spans = [e for e in events if e.get("ph") == "X" and "dur" in e]
    if not spans:
        sys.exit(f"{path}: no complete ('X') events: not a trace of mimicpool bench train --profile")
    by_thread = collections.defaultdict(list)
    for e in spans:
        by_thread[e.get("tid", 0)].append(e)
    self_us, calls = collections.Counter(), collections.Counter()
    for evs in by_thread.values():
        evs.sort(key=lambda e: (e["ts"], -e["dur"]))
        stack = []  # [end, name, child time]
        def close(until):
            while stack and stack[-1][0] <= until:
                end, name, child, dur = stack.pop()
                self_us[name] += dur - child
                if stack:
                    stack[-1][2] += dur
        for e in evs:
            close(e["ts"])
            stack.append([e["ts"] + e["dur"], e["name"], 0.0, e["dur"]])
            calls[e["name"]] += 1
        close(float("inf"))
    total = sum(self_us.values())
    print(f"{path}: {total / 1e3:.1f} ms of operator time in {sum(calls.values())} calls")
    print(f"{'operator':40s} {'self ms':>9s} {'share':>6s} {'calls':>7s}")
    for name, us in self_us.most_common(rows):
        print(f"{name[:40]:40s} {us / 1e3:9.1f} {100 * us / total:5.1f}% {calls[name]:7d}")


if __name__ == "__main__":
    main()
