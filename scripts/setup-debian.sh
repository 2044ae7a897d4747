#!/usr/bin/env bash
# Installs everything kinex needs to build, test and benchmark on Debian 12, from Debian's packages.
# Idempotent: packages already present are not fetched again. The only place that names packages.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev libopenmesh-dev libceres-dev
  libpcl-dev libflann-dev
  ocl-icd-opencl-dev opencl-headers opencl-clhpp-headers pocl-opencl-icd
  nlohmann-json3-dev libcli11-dev
  libgtest-dev libbenchmark-dev
  libfcl-dev lld
  libocct-data-exchange-dev libocct-modeling-algorithms-dev libocct-modeling-data-dev libocct-foundation-dev libocct-ocaf-dev
  liburdfdom-tools python3 python3-jsonschema
  clang libclang-rt-14-dev
  slurm-wlm munge
  libqhull-dev libjs-three
  libmujoco-dev libsdformat-dev chromium
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
echo "setup: installing ${#missing[@]} packages: ${missing[*]}"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
