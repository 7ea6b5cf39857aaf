#!/usr/bin/env bash
# Install the Debian 12 packages epsil needs (only what is missing). Run as root.
set -euo pipefail
pkgs=(meson ninja-build pkg-config gcc cmake
      cyclonedds-dev cyclonedds-tools iceoryx libsundials-dev libhdf5-dev hdf5-tools
      libinih-dev libcjson-dev libcmocka-dev libcairo2-dev libsystemd-dev
      libnetfilter-queue-dev libmnl-dev g++ fastddsgen libfastrtps-dev libfastcdr-dev
      libcivetweb-dev libjs-dygraphs chromium
      openssl iproute2 procps iptables)
# node and npm (the MCAP check runs the official reader): Debian's packages, unless a node that
# brings its own npm is installed already (Debian's npm conflicts with such a nodejs)
command -v node >/dev/null 2>&1 || pkgs+=(nodejs)
command -v npm >/dev/null 2>&1 || pkgs+=(npm)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "epsil: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
