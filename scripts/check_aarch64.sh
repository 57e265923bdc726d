#!/usr/bin/env bash
# Builds dmptools for aarch64 and runs tests there, on an x86-64 Debian machine, under qemu-user
# emulation (docs/performance.md, "Other architectures"): an arm64 Debian bookworm in ROOT, the
# wheels of the dependencies downloaded for aarch64 by the host's pip, the source tree copied in,
# `pip install .` (the portable build, which on aarch64 compiles the baseline module alone) and
# pytest on the tests given (default: the core's tests). Needs root, network access to Debian's and
# PyPI's registries, and about 6 GB of disk; emulation makes it slow (tens of minutes).
#
#   sudo scripts/check_aarch64.sh [ROOT] [TEST ...]      (ROOT default /tmp/dmptools-arm64)
set -euo pipefail
ROOT=${1:-/tmp/dmptools-arm64}
shift || true
TESTS=("$@")
[ ${#TESTS[@]} -gt 0 ] || TESTS=(tests/test_kernel_levels.py tests/test_dmp_ops.py tests/test_aldmp_ops.py
                                  tests/test_distance.py tests/test_validation.py)
SRC=$(cd "$(dirname "$0")/.." && pwd)

# 1. qemu-user with binfmt_misc, so that the arm64 programs of ROOT run here
if [ ! -e /proc/sys/fs/binfmt_misc/qemu-aarch64 ]; then
  apt-get install -y -q qemu-user-static debootstrap
  mountpoint -q /proc/sys/fs/binfmt_misc || mount -t binfmt_misc binfmt_misc /proc/sys/fs/binfmt_misc
  cat /usr/lib/binfmt.d/qemu-aarch64.conf > /proc/sys/fs/binfmt_misc/register
fi
# 2. an arm64 Debian with Python and a compiler
if [ ! -x "$ROOT/usr/bin/python3" ]; then
  debootstrap --arch=arm64 --variant=minbase \
    --include=python3,python3-dev,python3-venv,python3-pip,g++,cmake,ninja-build,ca-certificates \
    bookworm "$ROOT" http://deb.debian.org/debian
fi
# 3. the dependencies' aarch64 wheels, fetched by the host's pip (fast) and installed offline in ROOT.
# torch: the newest release with an aarch64 CPU build on PyPI that runs here (PyPI's 2.13.0 for
# aarch64 wants CUDA), fetched without its requirements: the host's pip judges their markers by the
# host, so it asks for torch's x86-64 CUDA wheels, which are not needed on the CPU (and which the
# registry may not hold at the pinned versions); the requirements that the CPU needs are listed.
WHEELS="$ROOT/wheels"
mkdir -p "$WHEELS"
if ! ls "$WHEELS"/torch-*.whl > /dev/null 2>&1; then
  AARCH64=(--only-binary=:all: --python-version 3.11 --platform manylinux_2_28_aarch64
           --platform manylinux_2_17_aarch64 --platform manylinux2014_aarch64)
  pip download -q -d "$WHEELS" "${AARCH64[@]}" --no-deps torch==2.9.1
  pip download -q -d "$WHEELS" "${AARCH64[@]}" filelock typing-extensions sympy networkx jinja2 fsspec \
    numpy typer opencv-python-headless scikit-learn scikit-image matplotlib mujoco==4.0.1 \
    pytest scikit-build-core pybind11 cmeel-eigen
fi
# 4. the source tree (without its build products) into ROOT, then build and test there
rm -rf "$ROOT/src" && mkdir -p "$ROOT/src"
git -C "$SRC" ls-files -z | (cd "$SRC" && xargs -0 cp --parents -t "$ROOT/src")
# mounted for the run and unmounted after it, so that removing ROOT later cannot reach ../shared
trap 'for m in shared sys proc; do mountpoint -q "$ROOT/$m" && umount "$ROOT/$m"; done' EXIT
mkdir -p "$ROOT/shared" && { mountpoint -q "$ROOT/shared" || mount --bind -o ro "$SRC/../shared" "$ROOT/shared"; }
mountpoint -q "$ROOT/proc" || mount -t proc proc "$ROOT/proc"
mountpoint -q "$ROOT/sys" || mount -t sysfs sysfs "$ROOT/sys"  # torch reads the CPUs' list there
# a clean environment: the host's PIP_* settings name its own folders
chroot "$ROOT" /usr/bin/env -i HOME=/root PATH=/usr/local/bin:/usr/bin:/bin LANG=C.UTF-8 /bin/bash -c "
  set -euo pipefail
  cd /src
  [ -x /venv/bin/python ] || python3 -m venv /venv
  . /venv/bin/activate
  pip install -q --no-index --find-links /wheels --no-deps /wheels/torch-*.whl
  pip install -q --no-index --find-links /wheels numpy typer opencv-python-headless scikit-learn scikit-image \
    matplotlib mujoco==4.0.1 pytest scikit-build-core pybind11 cmeel-eigen filelock sympy networkx jinja2 fsspec
  pip install -q --no-index --find-links /wheels --no-build-isolation --no-deps . -v 2>&1 | grep -E 'Building|Built|error' || true
  uname -m
  python -m dmptools info
  OMP_NUM_THREADS=1 python -m pytest -q -p no:cacheprovider ${TESTS[*]}
"
