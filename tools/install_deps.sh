#!/usr/bin/env bash
# Installs every system package bevstruct needs, from Debian 12's apt only.
# Idempotent: packages already present are skipped quickly. Run as root.
set -euo pipefail
PKGS=(
  build-essential cmake ninja-build pkg-config git   # toolchain
  libeigen3-dev                                      # fixed-size linear algebra, Kalman filter
  libopencv-dev                                      # image ops, Hough, LSD, DNN (ONNX) inference
  nlohmann-json3-dev                                 # JSON: Ouster metadata, map.json, configs
  catch2                                             # C++ tests (2.13)
  pybind11-dev python3-pybind11                      # the Python extension
  python3-dev python3-venv python3-pip python3-setuptools python3-wheel
  python3-numpy python3-pytest python3-yaml          # Python API, tests, YAML configs
)
if [ "${BEVSTRUCT_FULL_DEPS:-1}" = "1" ]; then
  PKGS+=(
    python3-matplotlib                               # pictures and plots
    python3-tqdm                                     # progress bars
    python3-pandas                                   # sweep result tables
    python3-sklearn                                  # DBSCAN baseline in benchmarks
    python3-scipy python3-pil python3-nbformat       # used directly (realdata, YOLO training, notebooks); also pulled in by the above
    python3-nbconvert python3-nbclient python3-ipykernel  # executing the notebooks in tests
    python3-dask python3-distributed                 # distributed parameter sweeps
    python3-torch python3-onnx                       # training/exporting the YOLO-OBB model
    clang-14 libfuzzer-14-dev libclang-rt-14-dev     # fuzz targets (C++)
    python3-hypothesis                               # property-based fuzzing of the Python readers
  )
fi
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[install_deps] installing: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "[install_deps] all ${#PKGS[@]} packages present"
fi
