#!/usr/bin/env bash
# NVIDIA Warp (warp-lang 1.18.0, the version mujoco-mjx 3.17.0 pins) for the card machine,
# in two parts: its wheel (149 MB) is larger than one device call carries (64 MiB, the
# working tree and .whl's MuJoCo wheels, 37 MiB, included). The first part is FIRST_MB
# (default 20) so that it travels beside .whl; the second is the rest (about 60 MB).
#
#   here, from the repo root: bash benchmarks/pack_warp.sh        -> .warp/warp.tar.xz.part-0{0,1}
#   device call 1: carry [".whl", ".warp/warp.tar.xz.part-00"], any step (the part stays on
#     the warm machine: ignored files are kept for 30 s after a call)
#   device call 2, at once: carry [".warp/warp.tar.xz.part-01"]; run_gpu.sh finds both parts,
#     unpacks them into .warp/site and puts it on PYTHONPATH (the mjx-warp steps need it).
#
# Left out of the tree: warp/bin/warp-clang.so (Warp's CPU compiler: the card compiles with
# NVRTC, inside warp.so), warp/examples and warp/tests. What is left, xz'd, is 79 MB.
set -euo pipefail
VERSION=1.18.0
mkdir -p .warp && cd .warp
rm -rf tree warp.tar.xz warp.tar.xz.part-*
python3 -m pip download -q --no-deps --only-binary=:all: --platform manylinux_2_28_x86_64 \
  --python-version 3.12 --implementation py -d wheel "warp-lang==$VERSION"
mkdir tree
python3 -m zipfile -e wheel/warp_lang-"$VERSION"-*.whl tree
rm -rf tree/warp/bin/warp-clang.so tree/warp/examples tree/warp/tests
tar -C tree -cf - . | xz -T0 -9 > warp.tar.xz
head -c "${FIRST_MB:-20}000000" warp.tar.xz > warp.tar.xz.part-00
tail -c +"$(( ${FIRST_MB:-20}000000 + 1 ))" warp.tar.xz > warp.tar.xz.part-01
rm -rf tree wheel warp.tar.xz
ls -la
