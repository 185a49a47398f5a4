#!/usr/bin/python3
"""scripts/import_motion.py on small files written here in each format's documented layout (ctest:
ImportMotion.GmrPickleAndMjlabNpz).

    /usr/bin/python3 tests/motion_data/import_motion_test.py MIMICPOOL_BINARY SOURCE_DIR

GMR's pickle (root_rot x y z w) and mjlab's npz (body_quat_w w x y z, root = body 0) become a dataset that
`mimicpool motion check` accepts, with the quaternions in mimicpool's w-first order; a pickle that names any
global beyond numpy's array reconstruction is refused by name and runs nothing; joint columns of another count
or order are refused naming the field; a broken file in a folder is named and the rest is imported.
"""

import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import h5py
import numpy as np

BINARY, SOURCE = sys.argv[1], Path(sys.argv[2])
SCRIPT = SOURCE / "scripts" / "import_motion.py"
ROBOT = SOURCE / "configs" / "robots" / "g1.toml"
J = 29
DEFAULT = np.array([-0.2, 0, 0, 0.4, -0.2, 0, -0.2, 0, 0, 0.4, -0.2, 0, 0, 0, 0,
                    0, 0.4, 0, 1.2, 0, 0, 0, 0, -0.4, 0, 1.2, 0, 0, 0])


def run(*args):
    p = subprocess.run(["/usr/bin/python3", str(SCRIPT), *map(str, args)], capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


def standing(n, fps):
    """A standing G1 turning slowly about z: root (n, 3), yaw (n,), joints (n, J)."""
    t = np.arange(n) / fps
    root = np.stack([0.1 * t, np.zeros(n), np.full(n, 0.78)], axis=1)
    yaw = 0.5 * t
    dof = np.tile(DEFAULT, (n, 1)) + 0.05 * np.sin(t)[:, None]
    return root, yaw, dof


class Exploit:
    """What a hostile pickle does: call a function of its choosing while it is read."""

    def __init__(self, mark):
        self.mark = mark

    def __reduce__(self):
        return (os.system, (f"touch {self.mark}",))


class ImportMotion(unittest.TestCase):
    def setUp(self):
        self.dir = Path(tempfile.mkdtemp(prefix="mimicpool_import_"))

    def tearDown(self):
        shutil.rmtree(self.dir, ignore_errors=True)

    def check_dataset(self, out, clip, fps, root, yaw):
        p = subprocess.run([BINARY, "motion", "check", str(out)], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        with h5py.File(out) as f:
            self.assertEqual(len(f.attrs["joint_names"]), J)
            self.assertEqual(f.attrs["joint_names"][3], "left_knee_joint")
            c = f["clips"][clip]
            self.assertAlmostEqual(c.attrs["fps"], fps)
            self.assertEqual(c["root_quat"].attrs["convention"], "wxyz")
            np.testing.assert_allclose(c["root_pos"][:], root, atol=1e-12)
            q = c["root_quat"][:]
            np.testing.assert_allclose(q[:, 0], np.cos(yaw / 2), atol=1e-12)  # w first
            np.testing.assert_allclose(q[:, 3], np.sin(yaw / 2), atol=1e-12)
            return c["joint_pos"][:], c.attrs["split"]

    def test_gmr_pickle(self):
        root, yaw, dof = standing(40, 30.0)
        xyzw = np.stack([np.zeros(40), np.zeros(40), np.sin(yaw / 2), np.cos(yaw / 2)], axis=1)
        motion = {"root_pos": root, "root_rot": xyzw, "dof_pos": dof, "fps": 30,
                  "local_body_pos": np.zeros((40, 3, 3)), "link_body_list": ["pelvis", "torso_link", "head"]}
        (self.dir / "walk_01.pkl").write_bytes(pickle.dumps(motion))
        out = self.dir / "gmr.h5"
        rc, text = run("--format", "gmr-pkl", self.dir / "walk_01.pkl", "--out", out, "--test", "walk_*")
        self.assertEqual(rc, 0, text)
        joints, split = self.check_dataset(out, "walk_01", 30.0, root, yaw)
        np.testing.assert_allclose(joints, dof, atol=1e-12)
        self.assertEqual(split, "test")

    def test_a_pickle_that_names_other_code_is_refused_and_runs_nothing(self):
        mark = self.dir / "ran"
        (self.dir / "evil.pkl").write_bytes(pickle.dumps({"root_pos": Exploit(mark)}))
        rc, text = run("--format", "gmr-pkl", self.dir / "evil.pkl", "--out", self.dir / "x.h5")
        self.assertEqual(rc, 1, text)
        self.assertIn("evil.pkl: refuses to load 'posix.system': only numpy arrays and plain types", text)
        self.assertFalse(mark.exists())
        self.assertFalse((self.dir / "x.h5").exists())

    def test_joint_columns_of_another_count_or_order_are_refused_naming_the_field(self):
        root, yaw, dof = standing(10, 50.0)
        xyzw = np.tile([0, 0, 0, 1.0], (10, 1))
        (self.dir / "short.pkl").write_bytes(pickle.dumps({"root_pos": root, "root_rot": xyzw,
                                                           "dof_pos": dof[:, :28], "fps": 50}))
        rc, text = run("--format", "gmr-pkl", self.dir / "short.pkl", "--out", self.dir / "x.h5")
        self.assertEqual(rc, 1, text)
        self.assertIn("short.pkl: dof_pos: expected 29 columns, got 28", text)
        names = ["left_hip_pitch_joint", "left_hip_roll_joint", "left_hip_yaw_joint", "left_ankle_pitch_joint"]
        np.savez(self.dir / "order.npz", joint_pos=dof, body_pos_w=root[:, None, :],
                 body_quat_w=np.tile([1.0, 0, 0, 0], (10, 1, 1)), fps=np.array([50.0]),
                 joint_names=np.array(names + ["x"] * 25))
        rc, text = run("--format", "mjlab-npz", self.dir / "order.npz", "--out", self.dir / "x.h5")
        self.assertEqual(rc, 1, text)
        self.assertIn("order.npz: joint_names: column 3 is 'left_ankle_pitch_joint', the robot's joint 3 is "
                      "'left_knee_joint'", text)

    def test_mjlab_npz_and_a_folder_with_a_broken_file(self):
        root, yaw, dof = standing(60, 50.0)
        wxyz = np.stack([np.cos(yaw / 2), np.zeros(60), np.zeros(60), np.sin(yaw / 2)], axis=1)
        bodies = 3  # the pelvis first (MuJoCo's depth-first order), then two others
        pos = np.concatenate([root[:, None, :], np.ones((60, bodies - 1, 3))], axis=1)
        quat = np.concatenate([wxyz[:, None, :], np.tile([1.0, 0, 0, 0], (60, bodies - 1, 1))], axis=1)
        folder = self.dir / "npz"
        folder.mkdir()
        np.savez(folder / "dance.npz", joint_pos=dof, joint_vel=np.zeros_like(dof), body_pos_w=pos,
                 body_quat_w=quat, body_lin_vel_w=np.zeros_like(pos), body_ang_vel_w=np.zeros_like(pos),
                 fps=np.array([50.0]))
        (folder / "broken.npz").write_bytes(b"not a zip")
        out = self.dir / "npz.h5"
        rc, text = run("--format", "mjlab-npz", folder, "--out", out)
        self.assertEqual(rc, 1, text)  # one file failed: named, the rest imported
        self.assertIn("broken.npz: not a readable npz", text)
        self.assertIn("1 clips (0 test) written", text)
        joints, split = self.check_dataset(out, "dance", 50.0, root, yaw)
        np.testing.assert_allclose(joints, dof, atol=1e-12)
        self.assertEqual(split, "train")


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1], verbosity=2)
