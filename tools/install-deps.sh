#!/usr/bin/env bash
# Install what PerceptFoam builds and runs with, from Debian 12's packages (needs root).
set -euo pipefail
packages=(
  build-essential cmake git ca-certificates
  openfoam                      # OpenFOAM.com v1912: overPimpleDyMFoam, blockMesh, ... and libraries
  libeigen3-dev nlohmann-json3-dev libcli11-dev libhdf5-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  python3-matplotlib python3-numpy python3-h5py python3-scipy   # scipy.stats: the studies' tests
  python3-torch                 # the PyTorch round trip of the weights files (tools.torch_roundtrip)
  python3-dev pybind11-dev      # the Python module perceptfoam (python/, Gymnasium API)
  bzip2 xz-utils patch          # unpacking OpenFOAM's source package for its headers
  slurm-wlm munge               # the slurm executor's tests: a one-node cluster (tools/slurm-local.sh)
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
fi
echo "install-deps: all packages present"
