#!/usr/bin/env bash
# Installs every build and test dependency of mimicpool from Debian 12 packages.
# Idempotent: packages already present are left as they are. Runs as root or through sudo.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config
  libmujoco-dev          # MuJoCo 2.2.2 physics
  libeigen3-dev          # small dense linear algebra (IK, kinematics)
  libtorch-dev           # LibTorch 1.13 (CPU), trainer/ only
  libgloo-dev            # Gloo headers for LibTorch's c10d (multi-process training)
  libopenblas0-pthread   # fast BLAS for LibTorch (reference BLAS is ~10x slower)
  libtbb-dev             # worker thread arena of the env pool
  libhdf5-dev            # motion dataset files
  libcli11-dev           # command line
  libgtest-dev           # unit tests
  libtomlplusplus-dev    # TOML config files
  nlohmann-json3-dev     # JSON outputs (eval summary, policy layout)
  libosmesa6-dev         # software OpenGL context for offscreen rendering (mimicpool play)
  libpng-dev             # PNG contact sheets (mimicpool play)
  ffmpeg                 # H.264 encoding of rendered rollouts (play pipes raw frames to the program)
  hdf5-tools             # h5dump, used by a schema test
  python3-h5py           # a second reader of our datasets, used by a test
  python3-torch          # loads exported TorchScript in a test
  python3-onnx           # ONNX export and its check (scripts/export_onnx.py, tests/trainer/onnx_test.py)
  python3-matplotlib     # learning-curve plots (scripts/plot_metrics.py)
  libhiredis-dev         # Redis client of `serve` and `stream` (TWIST's deployment architecture)
  redis-server           # the Redis server the serve tests start on loopback
  clang libclang-rt-14-dev  # libFuzzer and the sanitizer runtimes (scripts/fuzz.sh, run_tests.sh --sanitize)
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install_deps.sh: run as root or install sudo" >&2; exit 1; }
  SUDO="sudo"
fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps.sh: all ${#PACKAGES[@]} packages already installed"
  exit 0
fi

echo "install_deps.sh: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
