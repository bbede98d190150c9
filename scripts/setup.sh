#!/usr/bin/env bash
# Installs the system packages wmra needs on Debian (idempotent, quiet).
#   clang + libclang-dev: the opencv crate generates its bindings with clang.
#   linux-libc-dev: linux/videodev2.h, which the v4l crate's bindings (bindgen) are made from.
#   libopencv-dev + pkg-config: OpenCV itself (SIFT, CamShift) and its discovery.
#   mesa-vulkan-drivers, libegl1, libegl-mesa0, libgl1-mesa-dri: CPU rendering for wgpu
#   (lavapipe through Vulkan, llvmpipe through GL) on machines without a GPU.
#   fonts-dejavu-core: the font of the trial plots (weights.png, velocities.png).
#   chromium + chromium-driver: headless Chromium and its WebDriver (chromedriver), which the
#   operator console's end-to-end tests (tests/console.rs) drive.
#   qemu-user: an emulated CPU without AVX or FMA for scripts/check-determinism.sh.
# With --slurm, also what scripts/slurm-local.sh needs for its one-node Slurm cluster:
#   slurm-wlm (slurmctld, slurmd, sbatch/squeue/scontrol), munge (Slurm's authentication).
# (The emulated T7's Lua 5.1, mlua's vendored source, builds with the C compiler Rust links with.)
set -euo pipefail
PKGS=(clang libclang-dev linux-libc-dev libopencv-dev pkg-config mesa-vulkan-drivers libegl1 libegl-mesa0 libgl1-mesa-dri fonts-dejavu-core chromium chromium-driver qemu-user)
for arg in "$@"; do
  case "$arg" in
    --slurm) PKGS+=(slurm-wlm munge) ;;
    *) echo "usage: $0 [--slurm]" >&2; exit 2 ;;
  esac
done
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
