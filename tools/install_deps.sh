#!/usr/bin/env bash
# Installs the system packages bevstruct builds against, from Debian's apt
# (Debian 12 or 13; run as root). Python packages come from PyPI instead
# (tools/setup_venv.sh). Idempotent: present packages are skipped quickly.
#   BEVSTRUCT_FULL_DEPS=0  only what `pip install .` and the demo need
#                          (no Catch2, no clang/libFuzzer)
set -euo pipefail
[ -r /etc/debian_version ] || { echo "[install_deps] not a Debian system: install the packages listed in $0 by hand" >&2; exit 1; }
DEB=$(cut -d. -f1 /etc/debian_version)
PKGS=(
  build-essential cmake ninja-build pkg-config git   # toolchain
  libeigen3-dev                                      # fixed-size linear algebra, the Kalman filter
  libopencv-dev                                      # image work, Hough, LSD, DNN (ONNX) inference, PNG
  nlohmann-json3-dev                                 # map.json, gt.json, configs, Ouster metadata
)
# ONNX Runtime's C++ API for the YOLO backend: Debian 13 packages it, 12 does not
# (there the Python binding uses the onnxruntime package from PyPI).
[ "$DEB" -ge 13 ] 2>/dev/null && PKGS+=(libonnxruntime-dev)
if [ "${BEVSTRUCT_FULL_DEPS:-1}" = "1" ]; then
  PKGS+=(
    catch2                                           # C++ tests (2.13 on Debian 12, 3.x on Debian 13)
    clang libclang-rt-dev                            # libFuzzer targets (clang 14 on Debian 12, 19 on 13)
  )
fi
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" != 0 ]; then
    echo "[install_deps] missing Debian packages: ${missing[*]} (run as root, or: sudo apt-get install ${missing[*]})" >&2
    exit 1
  fi
  echo "[install_deps] Debian $DEB: apt-get install ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  echo "[install_deps] done"
else
  echo "[install_deps] Debian $DEB: all ${#PKGS[@]} packages present"
fi
