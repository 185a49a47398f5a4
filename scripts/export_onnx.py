#!/usr/bin/python3
"""Exports a mimicpool policy (policy.pt from `mimicpool export`) to ONNX, as rsl_rl exports its policies.

    /usr/bin/python3 scripts/export_onnx.py runs/teacher/policy.pt [--out policy.onnx] [--opset 11] [--check]

The policy.json beside the .pt must describe it: its policy_pt_fnv1a64 (when present) must be the FNV-1a 64 of
the .pt's bytes, observation.dim the module's input size and len(joint_names) its action count; a mismatch is
refused (exit status 1) before anything is written. The graph reads "obs" [batch, dim] and writes "actions"
[batch, actions], the normaliser inside as in the TorchScript module; its metadata_props carry the source's
checksum and sizes. --check runs onnx's full checker and compares the graph, evaluated by scripts/onnx_eval.py
(Debian's onnx 1.12 has no reference evaluator and there is no onnxruntime package), with the TorchScript
module on random and normaliser-shaped inputs. Needs Debian's python3-torch, python3-numpy and python3-onnx.
"""

import argparse
import io
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import onnx
import torch

sys.dont_write_bytecode = True  # no __pycache__ left in the source tree
sys.path.insert(0, str(Path(__file__).resolve().parent))
import onnx_eval  # noqa: E402

TOLERANCE = 1e-4  # max abs difference of actions, float32 evaluation on both sides
FNV_OFFSET, FNV_PRIME, MASK64 = 0xCBF29CE484222325, 0x100000001B3, (1 << 64) - 1


class Refused(Exception):
    """A problem with the inputs or the result; the message names the file and the field."""


def fnv1a64_hex(data: bytes) -> str:
    # Same as envs/common/checksum.h's ChecksumHex: 16 lowercase hex digits.
    h = FNV_OFFSET
    for byte in data:
        h = ((h ^ byte) * FNV_PRIME) & MASK64
    return f"{h:016x}"


def read_spec(json_path: Path) -> dict:
    """The fields of policy.json this script relies on, checked."""
    try:
        text = json_path.read_bytes()
    except OSError as e:
        raise Refused(f"{json_path}: cannot read the policy.json beside the module ({e.strerror})") from e
    try:
        j = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise Refused(f"{json_path}: not valid JSON ({e})") from e
    if not isinstance(j, dict):
        raise Refused(f"{json_path}: expected a JSON object")
    dim = j.get("observation", {}).get("dim") if isinstance(j.get("observation"), dict) else None
    if not isinstance(dim, int) or isinstance(dim, bool) or dim <= 0:
        raise Refused(f"{json_path}: observation.dim: expected a positive integer, got {dim!r}")
    joints = j.get("joint_names")
    if not isinstance(joints, list) or not joints or not all(isinstance(n, str) for n in joints):
        raise Refused(f"{json_path}: joint_names: expected a non-empty list of strings")
    checksum = j.get("policy_pt_fnv1a64", "")
    if not isinstance(checksum, str):
        raise Refused(f"{json_path}: policy_pt_fnv1a64: expected a hex string, got {checksum!r}")
    return {
        "obs_dim": dim,
        "action_dim": len(joints),
        "checksum": checksum.lower(),
        "json_checksum": fnv1a64_hex(text),
        "task": str(j.get("task", "")),
        "robot": str(j.get("robot", "")),
        "observation_group": str(j.get("observation_group", "")),
        "iteration": str(j.get("iteration", "")),
    }


def load_module(pt_path: Path, json_path: Path, spec: dict):
    """Checks the bytes against policy.json, then loads those same bytes (no second read to race with)."""
    try:
        data = pt_path.read_bytes()
    except OSError as e:
        raise Refused(f"{pt_path}: cannot read ({e.strerror})") from e
    actual = fnv1a64_hex(data)
    if spec["checksum"] and actual != spec["checksum"]:
        raise Refused(
            f"{pt_path}: FNV-1a 64 of the file is {actual}, but {json_path} policy_pt_fnv1a64 is "
            f"{spec['checksum']}: the module is damaged or is not the one this policy.json describes"
        )
    try:
        module = torch.jit.load(io.BytesIO(data), map_location="cpu")
    except Exception as e:  # LibTorch raises RuntimeError and others for a bad archive
        raise Refused(f"{pt_path}: not a loadable TorchScript module ({str(e).splitlines()[0]})") from e
    module.eval()
    return module, actual


def check_sizes(module, pt_path: Path, json_path: Path, spec: dict) -> None:
    """observation.dim and len(joint_names) against what the module reads and writes."""
    mean = getattr(module, "obs_mean", None)  # export.cc's normaliser buffer
    if isinstance(mean, torch.Tensor) and mean.numel() != spec["obs_dim"]:
        raise Refused(
            f"{json_path}: observation.dim is {spec['obs_dim']}, but {pt_path} normalises "
            f"{mean.numel()} inputs (obs_mean)"
        )
    try:
        with torch.no_grad():
            out = module(torch.zeros(1, spec["obs_dim"]))
    except Exception as e:
        raise Refused(
            f"{json_path}: observation.dim is {spec['obs_dim']}, and {pt_path} does not accept "
            f"[1, {spec['obs_dim']}] ({str(e).splitlines()[0]})"
        ) from e
    if tuple(out.shape) != (1, spec["action_dim"]):
        raise Refused(
            f"{json_path}: joint_names has {spec['action_dim']} joints, but {pt_path} writes actions of "
            f"shape {list(out.shape[1:])} per row"
        )


def export(module, obs_dim: int, opset: int) -> onnx.ModelProto:
    buf = io.BytesIO()
    with warnings.catch_warnings():
        # A ScriptModule has no Python signature to inspect; torch says so and carries on.
        warnings.filterwarnings("ignore", message="no signature found")
        torch.onnx.export(
            module,
            (torch.zeros(1, obs_dim),),
            buf,
            input_names=["obs"],
            output_names=["actions"],
            dynamic_axes={"obs": {0: "batch"}, "actions": {0: "batch"}},
            opset_version=opset,
            do_constant_folding=True,
        )
    return onnx.load_from_string(buf.getvalue())


def dims(value_info) -> list:
    return [d.dim_param or d.dim_value for d in value_info.type.tensor_type.shape.dim]


def annotate(model: onnx.ModelProto, pt_path: Path, pt_checksum: str, spec: dict) -> None:
    """Ties the graph to its source: a deployment can compare these with policy.json."""
    io_dims = (dims(model.graph.input[0]), dims(model.graph.output[0]))
    if io_dims != (["batch", spec["obs_dim"]], ["batch", spec["action_dim"]]):
        raise Refused(f"{pt_path}: the exported graph maps {io_dims[0]} to {io_dims[1]}, not [batch, obs_dim] "
                      f"to [batch, action_dim]")
    meta = {
        "format": "mimicpool-policy-onnx",
        "source": pt_path.name,
        "policy_pt_fnv1a64": pt_checksum,
        "policy_json_fnv1a64": spec["json_checksum"],
        "obs_dim": str(spec["obs_dim"]),
        "action_dim": str(spec["action_dim"]),
        "task": spec["task"],
        "robot": spec["robot"],
        "observation_group": spec["observation_group"],
        "iteration": spec["iteration"],
    }
    del model.metadata_props[:]
    onnx.helper.set_model_props(model, meta)


def check_inputs(module, obs_dim: int, seed: int = 0) -> np.ndarray:
    """Random rows, rows shaped like the training data (the normaliser's mean and std) and rows past its clamp."""
    rng = np.random.default_rng(seed)
    rows = [rng.standard_normal((64, obs_dim)), np.zeros((1, obs_dim))]
    mean, std = getattr(module, "obs_mean", None), getattr(module, "obs_std", None)
    if isinstance(mean, torch.Tensor) and isinstance(std, torch.Tensor):
        m, s = mean.numpy().astype(np.float64), std.numpy().astype(np.float64)
        rows.append(m + s * rng.standard_normal((64, obs_dim)))
        rows.append(m + s * rng.uniform(-30.0, 30.0, (8, obs_dim)))  # |z| > 10 is clamped
    return np.concatenate(rows).astype(np.float32)


def run_checker(model: onnx.ModelProto, full_check: bool) -> None:
    try:
        onnx.checker.check_model(model, full_check=full_check)
    except (onnx.checker.ValidationError, onnx.shape_inference.InferenceError) as e:
        raise Refused(f"onnx checker (full_check={full_check}): {e}") from e


def verify(model: onnx.ModelProto, module, obs_dim: int) -> float:
    """The full checker, then the graph against the module; returns the max abs difference."""
    run_checker(model, full_check=True)
    obs = check_inputs(module, obs_dim)
    worst = 0.0
    for batch in (obs[:1], obs):  # batch 1 and many rows: the batch axis is dynamic
        with torch.no_grad():
            want = module(torch.from_numpy(batch)).numpy()
        try:
            got = onnx_eval.run(model, {"obs": batch})["actions"]
        except onnx_eval.UnsupportedOp as e:
            raise Refused(str(e)) from e
        if got.shape != want.shape:
            raise Refused(f"numpy evaluation gives actions of shape {got.shape}, TorchScript {want.shape}")
        worst = max(worst, float(np.max(np.abs(got.astype(np.float64) - want))))
    if not np.isfinite(worst) or worst > TOLERANCE:
        raise Refused(f"ONNX graph and TorchScript differ by {worst:.3g} (max abs), above {TOLERANCE:g}")
    return worst


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomically(path: Path, data: bytes) -> None:
    # A reader never sees half a model: write a temporary file in the same folder, then rename over.
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Export a mimicpool policy.pt (TorchScript) to ONNX.")
    ap.add_argument("policy", type=Path, help="policy.pt written by `mimicpool export` (policy.json beside it)")
    ap.add_argument("--out", type=Path, help="output file (default: POLICY with the .onnx extension)")
    ap.add_argument("--opset", type=int, default=11, help="ONNX opset (default 11, as rsl_rl; 9 to 17)")
    ap.add_argument("--check", action="store_true", help="full onnx checker + numpy evaluation vs TorchScript")
    args = ap.parse_args(argv)
    pt_path, json_path = args.policy, args.policy.with_suffix(".json")
    out = args.out or args.policy.with_suffix(".onnx")
    start = time.perf_counter()
    try:
        if not 9 <= args.opset <= onnx.defs.onnx_opset_version():
            raise Refused(f"--opset {args.opset}: expected 9 to {onnx.defs.onnx_opset_version()}")
        spec = read_spec(json_path)
        module, pt_checksum = load_module(pt_path, json_path, spec)
        check_sizes(module, pt_path, json_path, spec)
        model = export(module, spec["obs_dim"], args.opset)
        annotate(model, pt_path, pt_checksum, spec)
        run_checker(model, full_check=False)
        exported = time.perf_counter() - start
        diff = verify(model, module, spec["obs_dim"]) if args.check else None
        try:
            write_atomically(out, model.SerializeToString())
        except OSError as e:
            raise Refused(f"{out}: cannot write ({e.strerror})") from e
    except Refused as e:
        print(f"export_onnx: {e}", file=sys.stderr)
        return 1
    ops = sorted({n.op_type for n in model.graph.node})
    print(f"exported {out} (opset {args.opset}, {spec['obs_dim']} inputs -> {spec['action_dim']} actions; "
          f"ops {' '.join(ops)}) in {exported:.2f}s")
    if diff is not None:
        print(f"check: onnx full_check passed; max abs diff vs TorchScript {diff:.3g} (tolerance {TOLERANCE:g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
