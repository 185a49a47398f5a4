#!/usr/bin/python3
"""Motion files of other G1 stacks into a mimicpool motion dataset (docs/motion_format.md).

    /usr/bin/python3 scripts/import_motion.py --format gmr-pkl|mjlab-npz IN... --out D.h5
        [--robot configs/robots/g1.toml] [--test GLOB] [--fps F]

- gmr-pkl: GMR's retargeted motions as TWIST and TWIST2 keep them: a pickled dict with root_pos (N, 3, m),
  root_rot (N, 4, quaternion x y z w: w LAST), dof_pos (N, J, rad, the robot's joint order), fps, and optional
  local_body_pos / link_body_list. Unpickling runs code: the reader admits only numpy arrays, numpy scalars and
  plain types (dict, list, tuple, str, numbers); a file naming anything else is refused with that name.
- mjlab-npz: mjlab's and BeyondMimic's npz (numpy.savez): joint_pos (N, J), joint_vel, body_pos_w (N, B, 3),
  body_quat_w (N, B, 4, w FIRST), fps; the root is body 0 (the pelvis; or the one `body_names` names so). Read
  with allow_pickle=False.
A folder is read for files of the format's extension (sorted). Joint columns are checked against the robot
config's joints (their count, and their names where the file carries them: `joint_names`/`dof_names`); each
problem names the file and the field. A file that cannot be read is named with the reason and the rest go on
(exit 1 at the end). Clips are named by their file stem; `--test GLOB` (on file names, repeatable) puts the
matching clips in the test split. Needs Debian's python3-numpy and python3-h5py.
"""

import argparse
import fnmatch
import io
import pickle
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np


class MotionFileError(Exception):
    """A file that cannot be imported; the message names the file and the field."""


# The globals a pickle of numpy arrays needs (numpy 1.x and 2.x module names); nothing else is ever imported.
_ALLOWED_GLOBALS = {
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"),
    ("numpy._core.numeric", "_frombuffer"),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
}


class _RestrictedUnpickler(pickle.Unpickler):
    def __init__(self, data, path):
        super().__init__(io.BytesIO(data))
        self._path = path

    def find_class(self, module, name):
        if (module, name) in _ALLOWED_GLOBALS:
            return getattr(__import__(module, fromlist=[name]), name)
        raise MotionFileError(f"{self._path}: refuses to load '{module}.{name}': only numpy arrays and plain types are "
                           "admitted in a motion pickle (unpickling runs code)")

    def persistent_load(self, pid):
        raise MotionFileError(f"{self._path}: refuses a persistent reference in the pickle")


def _robot_joints(config_path):
    """The [robot] joints of a robot config, following `base = ...` (relative to the file)."""
    path = Path(config_path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise SystemExit(f"import_motion: {path}: cannot read the robot config ({e})")
    joints = data.get("robot", {}).get("joints")
    if joints is None and "base" in data:
        return _robot_joints(path.parent / data["base"])
    if not joints:
        raise SystemExit(f"import_motion: {path}: [robot] joints: missing")
    return [str(j) for j in joints]


def _matrix(value, path, field, columns=None, frames=None):
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as e:
        raise MotionFileError(f"{path}: {field}: not an array ({e})")
    if a.dtype.kind not in "fiu":
        raise MotionFileError(f"{path}: {field}: expected numbers, got {a.dtype}")
    a = a.astype(np.float64)
    if a.ndim != 2:
        raise MotionFileError(f"{path}: {field}: expected a 2-D array (frames, columns), got shape {a.shape}")
    if columns is not None and a.shape[1] != columns:
        raise MotionFileError(f"{path}: {field}: expected {columns} columns, got {a.shape[1]}")
    if frames is not None and a.shape[0] != frames:
        raise MotionFileError(f"{path}: {field}: {a.shape[0]} frames, the root has {frames}")
    if not np.all(np.isfinite(a)):
        row = int(np.argwhere(~np.isfinite(a))[0][0])
        raise MotionFileError(f"{path}: {field}: frame {row} holds a value that is not finite")
    return a


def _fps(value, path, override):
    if override:
        return override
    if value is None:
        raise MotionFileError(f"{path}: fps: missing (give --fps F)")
    try:
        f = float(np.asarray(value, dtype=np.float64).reshape(-1)[0])
    except (TypeError, ValueError, IndexError):
        raise MotionFileError(f"{path}: fps: expected a number, got {value!r:.60}")
    if not np.isfinite(f) or f <= 0:
        raise MotionFileError(f"{path}: fps: expected a rate > 0, got {f}")
    return f


def _check_names(names, joints, path, field):
    names = [str(n) for n in np.asarray(names).reshape(-1)]
    if names != joints:
        for i, (a, b) in enumerate(zip(names, joints)):
            if a != b:
                raise MotionFileError(f"{path}: {field}: column {i} is '{a}', the robot's joint {i} is '{b}'")
        raise MotionFileError(f"{path}: {field}: {len(names)} names, the robot has {len(joints)} joints")


def _normalised(quat_wxyz, path, field):
    n = np.linalg.norm(quat_wxyz, axis=1)
    if np.any(n < 1e-6):
        raise MotionFileError(f"{path}: {field}: frame {int(np.argmax(n < 1e-6))} is not a rotation (zero quaternion)")
    return quat_wxyz / n[:, None]


def read_gmr_pkl(path, joints, fps):
    try:
        data = _RestrictedUnpickler(Path(path).read_bytes(), path).load()
    except MotionFileError:
        raise
    except Exception as e:  # a damaged or foreign pickle
        raise MotionFileError(f"{path}: not a readable pickle ({type(e).__name__}: {e})")
    if not isinstance(data, dict):
        raise MotionFileError(f"{path}: expected a pickled dict (root_pos, root_rot, dof_pos, fps), got "
                           f"{type(data).__name__}")
    for key in ("root_pos", "root_rot", "dof_pos"):
        if key not in data:
            raise MotionFileError(f"{path}: {key}: missing (GMR's layout: root_pos, root_rot (x y z w), dof_pos, fps)")
    root_pos = _matrix(data["root_pos"], path, "root_pos", 3)
    n = root_pos.shape[0]
    xyzw = _matrix(data["root_rot"], path, "root_rot", 4, n)
    for key in ("dof_names", "joint_names"):
        if key in data:
            _check_names(data[key], joints, path, key)
    dof = _matrix(data["dof_pos"], path, "dof_pos", len(joints), n)
    quat = _normalised(xyzw[:, [3, 0, 1, 2]], path, "root_rot")  # x y z w -> w x y z
    return root_pos, quat, dof, _fps(data.get("fps"), path, fps)


def read_mjlab_npz(path, joints, fps):
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except Exception as e:
        raise MotionFileError(f"{path}: not a readable npz ({type(e).__name__}: {e})")
    for key in ("joint_pos", "body_pos_w", "body_quat_w"):
        if key not in data:
            raise MotionFileError(f"{path}: {key}: missing (mjlab's layout: joint_pos, joint_vel, body_pos_w, "
                               "body_quat_w (w x y z), fps)")
    pos, quat = data["body_pos_w"], data["body_quat_w"]
    if pos.ndim != 3 or pos.shape[2] != 3:
        raise MotionFileError(f"{path}: body_pos_w: expected shape (frames, bodies, 3), got {pos.shape}")
    if quat.ndim != 3 or quat.shape[2] != 4 or quat.shape[:2] != pos.shape[:2]:
        raise MotionFileError(f"{path}: body_quat_w: expected shape {pos.shape[:2] + (4,)}, got {quat.shape}")
    root = 0
    if "body_names" in data:
        names = [str(b) for b in data["body_names"].reshape(-1)]
        if "pelvis" not in names:
            raise MotionFileError(f"{path}: body_names: no 'pelvis' (the root body)")
        root = names.index("pelvis")
    if "joint_names" in data:
        _check_names(data["joint_names"], joints, path, "joint_names")
    root_pos = _matrix(pos[:, root, :], path, f"body_pos_w[:, {root}]", 3)
    n = root_pos.shape[0]
    q = _normalised(_matrix(quat[:, root, :], path, f"body_quat_w[:, {root}]", 4, n), path, "body_quat_w")
    dof = _matrix(data["joint_pos"], path, "joint_pos", len(joints), n)
    return root_pos, q, dof, _fps(data.get("fps"), path, fps)


READERS = {"gmr-pkl": (read_gmr_pkl, (".pkl",)), "mjlab-npz": (read_mjlab_npz, (".npz",))}


def _inputs(paths, extensions):
    files = []
    for p in map(Path, paths):
        if p.is_dir():
            files += sorted(f for f in p.rglob("*") if f.suffix.lower() in extensions and f.is_file())
        elif p.exists():
            files.append(p)
        else:
            raise SystemExit(f"import_motion: {p}: no such file or folder")
    return files


def _strings(values):
    return np.array(list(values), dtype=h5py.string_dtype("utf-8"))


def write_dataset(out, robot, joints, clips):
    """clips: [(name, source, split, tag, fps, root_pos, root_quat_wxyz, joint_pos)], in order."""
    out = Path(out)
    tmp = out.with_name(out.name + ".tmp.import")
    with h5py.File(tmp, "w") as f:
        f.attrs["format"] = "mimicpool-motion"
        f.attrs.create("format_version", 1, dtype=np.int32)
        f.attrs["robot"] = robot
        f.attrs["joint_names"] = _strings(joints)
        f.create_dataset("clip_order", data=_strings(c[0] for c in clips))
        group = f.create_group("clips")
        for name, source, split, tag, fps, root_pos, quat, dof in clips:
            g = group.create_group(name)
            g.attrs["fps"] = float(fps)
            g.attrs["source"] = source
            g.attrs["weight"] = 1.0
            g.attrs["tags"] = _strings([tag])
            g.attrs["split"] = split
            g.attrs["label"] = ""
            g.create_dataset("root_pos", data=root_pos)
            d = g.create_dataset("root_quat", data=quat)
            d.attrs["convention"] = "wxyz"
            g.create_dataset("joint_pos", data=dof)
    tmp.replace(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("inputs", nargs="+", help="files or folders")
    ap.add_argument("--format", required=True, choices=sorted(READERS))
    ap.add_argument("--out", required=True, help="the dataset to write (.h5)")
    ap.add_argument("--robot", default=str(Path(__file__).resolve().parent.parent / "configs/robots/g1.toml"))
    ap.add_argument("--test", action="append", default=[], help="file-name glob of test clips (repeatable)")
    ap.add_argument("--fps", type=float, default=0, help="frames per second when the files do not say")
    a = ap.parse_args(argv)
    if a.fps < 0 or not np.isfinite(a.fps):
        ap.error(f"--fps: expected a rate > 0 (or 0: the files' own), got {a.fps}")
    joints = _robot_joints(a.robot)
    robot = tomllib.loads(Path(a.robot).read_text()).get("robot", {}).get("name", "g1")
    reader, extensions = READERS[a.format]
    clips, names, failed = [], set(), 0
    files = _inputs(a.inputs, extensions)
    for i, path in enumerate(files):
        try:
            root_pos, quat, dof, fps = reader(str(path), joints, a.fps)
            if root_pos.shape[0] < 2:
                raise MotionFileError(f"{path}: {root_pos.shape[0]} frame(s): a clip needs at least 2")
        except (MotionFileError, ValueError, TypeError, IndexError, KeyError) as e:
            # MotionFileError names the file and field; anything else a malformed file raises still names the file.
            print(f"import_motion: {e}" if isinstance(e, MotionFileError) else
                  f"import_motion: {path}: cannot be imported ({type(e).__name__}: {e})", file=sys.stderr)
            failed += 1
            continue
        name, k = path.stem.replace("/", "_"), 2
        while name in names:
            name, k = f"{path.stem}_{k}", k + 1
        names.add(name)
        split = "test" if any(fnmatch.fnmatch(path.name, g) for g in a.test) else "train"
        clips.append((name, str(path), split, a.format, fps, root_pos, quat, dof))
        print(f"[{i + 1}/{len(files)}] {name}: {root_pos.shape[0]} frames at {fps:g} fps ({split})", flush=True)
    if not clips:
        print(f"import_motion: no clip imported ({failed} of {len(files)} files failed)", file=sys.stderr)
        return 1
    write_dataset(a.out, robot, joints, clips)
    n_test = sum(c[2] == "test" for c in clips)
    print(f"import_motion: {len(clips)} clips ({n_test} test) written to {a.out}; {failed} files failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
