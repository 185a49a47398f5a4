#!/usr/bin/python3
"""scripts/export_onnx.py on tiny policies the binary trains and exports (ctest: Onnx.ExportMatchesTorchScript).

    /usr/bin/python3 tests/trainer/onnx_test.py MIMICPOOL_BINARY SOURCE_DIR

A tracking teacher (silu + layer norm, the deployed shape) and stand policies with elu, relu and tanh, with and
without layer norm, each one PPO iteration: the ONNX file passes the full checker, the numpy evaluator
(scripts/onnx_eval.py) matches TorchScript within 1e-4, its metadata names the source; a policy.json that
disagrees with its module and a damaged module are refused with exit status 1, naming the file.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import numpy as np
import onnx
import torch

BINARY, SOURCE = sys.argv[1], Path(sys.argv[2])
SCRIPT = SOURCE / "scripts" / "export_onnx.py"
sys.dont_write_bytecode = True  # no __pycache__ left in the source tree
sys.path.insert(0, str(SOURCE / "scripts"))
import onnx_eval  # noqa: E402

TOLERANCE = 1e-4
COMMON = ["ppo.num_envs=8", "ppo.steps_per_env=8", "run.iterations=1", "run.deterministic=true"]
# name -> (config, overrides); one PPO iteration is enough: the graph, not the policy's quality, is under test.
POLICIES = {
    "teacher_silu_ln": ("configs/tasks/teacher_quickstart.toml", ['motion.datasets=["{data}"]']),
    "stand_elu": ("configs/tasks/stand_g1.toml", ["network.activation=elu", "network.layer_norm=false"]),
    "stand_relu_ln": ("configs/tasks/stand_g1.toml", ["network.activation=relu", "network.layer_norm=true"]),
    "stand_tanh": ("configs/tasks/stand_g1.toml", ["network.activation=tanh", "network.layer_norm=false"]),
}


def run(cmd, check=True):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if check and p.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} exited {p.returncode}:\n{p.stdout}\n{p.stderr}")
    return p


def export_onnx(pt, *args, check=True):
    return run(["/usr/bin/python3", str(SCRIPT), str(pt), *args], check=check)


class OnnxExport(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.root = Path(tempfile.mkdtemp(prefix="mimicpool_onnx_"))
        cls.addClassCleanup(shutil.rmtree, cls.root, ignore_errors=True)  # also when setUpClass fails
        data = cls.root / "stand.h5"
        run([BINARY, "motion", "synth", "--kinds", "stand", "--clips-per-kind", "2", "--no-infeasible",
             "--out", str(data)])
        for name, (config, overrides) in POLICIES.items():
            run([BINARY, "-j2", "train", "--config", str(SOURCE / config), "--runs-root", str(cls.root),
                 "--run", name, *COMMON, *(o.format(data=data) for o in overrides)])
            run([BINARY, "export", str(cls.root / name)])

    def assert_matches_torchscript(self, onnx_path, pt_path, spec):
        model = onnx.load(str(onnx_path))
        onnx.checker.check_model(model, full_check=True)
        module = torch.jit.load(str(pt_path))
        rng = np.random.default_rng(7)
        dim = spec["observation"]["dim"]
        mean, std = module.obs_mean.numpy(), module.obs_std.numpy()
        # Random rows, rows like the training data and rows past the normaliser's clamp.
        obs = np.concatenate([rng.standard_normal((32, dim)), mean + std * rng.standard_normal((32, dim)),
                              mean + std * rng.uniform(-30, 30, (8, dim))]).astype(np.float32)
        with torch.no_grad():
            want = module(torch.from_numpy(obs)).numpy()
        got = onnx_eval.run(model, {"obs": obs})["actions"]
        self.assertEqual(got.shape, (len(obs), len(spec["joint_names"])))
        diff = float(np.max(np.abs(got - want)))
        self.assertLessEqual(diff, TOLERANCE, f"{onnx_path}: max abs diff {diff}")
        # One-iteration policies act in about +-0.05 (small last-layer init), so 1e-4 alone is loose: also
        # bound the error relative to the actions' size (float32 rounding is ~1e-6 of it).
        scale = float(np.max(np.abs(want)))
        self.assertGreater(scale, 0.0)
        self.assertLessEqual(diff, TOLERANCE * scale, f"{onnx_path}: max abs diff {diff}, actions up to {scale}")
        return model, diff

    def test_every_activation_matches_torchscript(self):
        for name in POLICIES:
            with self.subTest(policy=name):
                pt = self.root / name / "policy.pt"
                spec = json.loads(pt.with_suffix(".json").read_text())
                p = export_onnx(pt, "--check")
                self.assertIn("max abs diff", p.stdout)
                model, diff = self.assert_matches_torchscript(pt.with_suffix(".onnx"), pt, spec)
                meta = {m.key: m.value for m in model.metadata_props}
                self.assertEqual(meta["policy_pt_fnv1a64"], spec["policy_pt_fnv1a64"])
                self.assertEqual(meta["obs_dim"], str(spec["observation"]["dim"]))
                self.assertEqual(meta["action_dim"], str(len(spec["joint_names"])))
                ops = {n.op_type for n in model.graph.node}
                layer_norm = "layer_norm=false" not in " ".join(POLICIES[name][1])
                self.assertEqual("ReduceMean" in ops, layer_norm, ops)  # opset 11 decomposes layer norm
                print(f"{name}: {p.stdout.splitlines()[0]}; test diff {diff:.3g}")

    def test_opset_17_layer_normalization(self):
        pt = self.root / "teacher_silu_ln" / "policy.pt"
        out = self.root / "teacher_opset17.onnx"
        export_onnx(pt, "--opset", "17", "--out", str(out))
        model, _ = self.assert_matches_torchscript(out, pt, json.loads(pt.with_suffix(".json").read_text()))
        self.assertIn("LayerNormalization", {n.op_type for n in model.graph.node})

    def test_evaluator_refuses_an_unknown_operator(self):
        h = onnx.helper
        graph = h.make_graph([h.make_node("Softplus", ["obs"], ["actions"])], "g",
                             [h.make_tensor_value_info("obs", onnx.TensorProto.FLOAT, ["batch", 3])],
                             [h.make_tensor_value_info("actions", onnx.TensorProto.FLOAT, ["batch", 3])])
        with self.assertRaisesRegex(onnx_eval.UnsupportedOp, "operator Softplus"):
            onnx_eval.run(h.make_model(graph), {"obs": np.zeros((1, 3), np.float32)})

    def copy_policy(self, name):
        # A fresh copy of one export to damage.
        d = self.root / name
        shutil.copytree(self.root / "stand_elu", d, ignore=shutil.ignore_patterns("*.onnx"))
        return d / "policy.pt", d / "policy.json"

    def assert_refused(self, pt, named_file, field):
        p = export_onnx(pt, check=False)
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertIn(str(named_file), p.stderr)
        self.assertIn(field, p.stderr)
        self.assertFalse(pt.with_suffix(".onnx").exists(), "nothing is written on a refusal")
        print(f"refused as expected: {p.stderr.strip()}")

    def test_mismatched_policy_json_is_refused(self):
        pt, js = self.copy_policy("bad_dim")
        spec = json.loads(js.read_text())
        spec["observation"]["dim"] += 1
        js.write_text(json.dumps(spec))
        self.assert_refused(pt, js, "observation.dim")

    def test_damaged_module_is_refused(self):
        pt, _ = self.copy_policy("bad_pt")
        data = bytearray(pt.read_bytes())
        data[len(data) // 2] ^= 0x01
        pt.write_bytes(bytes(data))
        self.assert_refused(pt, pt, "policy_pt_fnv1a64")


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1], verbosity=2)
