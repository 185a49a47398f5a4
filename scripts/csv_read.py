"""Reading the CSV files mimicpool writes (eval traces, retarget traces, AMO datasets' tables) for the plot scripts."""
import csv
import sys


def read_rows(path):
    """The rows as dicts; exits with the file's name on a missing, unreadable or empty file."""
    try:
        with open(path) as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        sys.exit(f"{path}: {e.strerror}")
    if not rows:
        sys.exit(f"{path}: no rows")
    return rows


def read_columns(path):
    """Every column as a list of floats, by name."""
    rows = read_rows(path)
    return {k: [float(r[k]) for r in rows] for k in rows[0]}
