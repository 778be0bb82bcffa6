#!/usr/bin/env bash
# Installs the Debian packages l2f needs (only those missing; apt-get update only then), then
# configures and builds into build/. Idempotent: a second run with nothing changed takes seconds.
#   deploy/setup.sh [--portable] [--build-type Release|Debug|RelWithDebInfo] [--sanitize LIST]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_type=Release
native=ON
sanitize=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --portable) native=OFF; shift ;;
    --build-type) build_type="$2"; shift 2 ;;
    --sanitize) sanitize="$2"; shift 2 ;;
    -h|--help) sed -n '2,/^[^#]/{/^#/p}' "$0"; exit 0 ;;
    *) echo "setup.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

packages=(cmake ninja-build g++ make pkg-config cyclonedds-dev cyclonedds-tools libeigen3-dev libprotobuf-dev
  protobuf-compiler libspdlog-dev libgtest-dev libcli11-dev nlohmann-json3-dev libbenchmark-dev
  gnuplot-nox iproute2 procps)
# One dpkg-query for all of them: the no-op path of this script is part of every train.sh run.
installed="$(dpkg-query -W -f='${Package} ${Status}\n' "${packages[@]}" 2>/dev/null | awk '/install ok installed/ {print $1}')"
missing=()
for p in "${packages[@]}"; do
  grep -qx "$p" <<<"$installed" || missing+=("$p")
done
if [[ ${#missing[@]} -gt 0 ]]; then
  echo "setup.sh: installing ${missing[*]}"
  sudo_cmd=()
  [[ $(id -u) -ne 0 ]] && sudo_cmd=(sudo)
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

jobs=$(nproc 2>/dev/null || echo 2)
build="$root/build"
options="-DCMAKE_BUILD_TYPE=$build_type -DL2F_NATIVE=$native -DL2F_SANITIZE=$sanitize ${L2F_CMAKE_ARGS:-}"
# Ninja for a new build folder (its no-op build takes milliseconds, make's seconds); an existing
# folder keeps the generator it was made with.
generator=()
[[ -f "$build/CMakeCache.txt" ]] || generator=(-G Ninja)
# Configure only when the folder is new or the options changed; a changed CMakeLists.txt or a new
# source file is picked up by the build step itself (globs use CONFIGURE_DEPENDS).
if [[ ! -f "$build/CMakeCache.txt" || "$(cat "$build/.l2f-setup-options" 2>/dev/null)" != "$options" ]]; then
  # shellcheck disable=SC2086
  cmake -S "$root" -B "$build" "${generator[@]}" $options > "$root/build.cmake.log" 2>&1 \
    || { cat "$root/build.cmake.log"; exit 1; }
  echo "$options" > "$build/.l2f-setup-options"
fi
cmake --build "$build" -j "$jobs"
