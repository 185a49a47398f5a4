#!/usr/bin/python3
"""A large motion dataset from a small one, for measuring the motion library at scale (docs/benchmarks.md):
every clip of IN copied N times (names suffixed _rK), in one HDF5 file of mimicpool's format.

  /usr/bin/python3 scripts/repeat_dataset.py IN.h5 N OUT.h5

The copies are written by h5py with an empty user block (no checksum line): mimicpool reads such files as
h5py-edited datasets (docs/motion_format.md)."""
import sys

import h5py
import numpy as np


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    src, n, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    if n < 1:
        sys.exit(f"{sys.argv[0]}: N must be >= 1 (got {n})")
    with h5py.File(src, "r") as f, h5py.File(out + ".tmp", "w", userblock_size=512) as g:
        for k, v in f.attrs.items():
            g.attrs[k] = v
        order = [s.decode() if isinstance(s, bytes) else s for s in f["clip_order"][:]]
        clips = g.create_group("clips")
        names = []
        frames = 0
        for r in range(n):
            for name in order:
                new = name if r == 0 else f"{name}_r{r}"
                f.copy(f["clips"][name], clips, name=new)
                names.append(new)
                frames += f["clips"][name]["root_pos"].shape[0]
        g.create_dataset("clip_order", data=np.array(names, dtype=object), dtype=h5py.string_dtype())
    import os

    os.replace(out + ".tmp", out)
    print(f"{out}: {len(names)} clips, {frames} frames ({len(order)} clips of {src} x {n})")


if __name__ == "__main__":
    main()
