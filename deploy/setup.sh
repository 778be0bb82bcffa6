#!/usr/bin/env bash
# Installs the Debian packages of deploy/debian-packages.txt that are missing (apt-get update
# only then), then configures and builds into build/, one line per phase; the whole output of
# apt, CMake and the build goes to log files whose paths it prints. Idempotent: a second run
# with nothing changed takes about a second.
#   deploy/setup.sh [--portable] [--build-type Release|Debug|RelWithDebInfo] [--sanitize LIST]
#                   [--build-dir DIR] [--no-build] [--list-packages] [--version]
# --portable: no -march=native. --sanitize address,undefined: a sanitizer build (use its own
# --build-dir). --no-build: install and configure only. --list-packages: print the package
# names and exit.
# Environment: L2F_CMAKE_ARGS (more CMake arguments, e.g. -DL2F_WERROR=ON).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
root="$L2F_ROOT"
build_type=Release native=ON sanitize="" build="$root/build" do_build=1 list_only=0
need_value() { [[ $# -ge 2 && -n "$2" ]] || l2f_usage_error "$1 needs a value"; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    --portable) native=OFF; shift ;;
    --build-type) need_value "$@"; build_type="$2"; shift 2 ;;
    --sanitize) need_value "$@"; sanitize="$2"; shift 2 ;;
    --build-dir) need_value "$@"; build="$(realpath -m "$2")"; shift 2 ;;
    --no-build) do_build=0; shift ;;
    --list-packages) list_only=1; shift ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
case "$build_type" in
  Release|Debug|RelWithDebInfo) ;;
  *) l2f_usage_error "--build-type must be Release, Debug or RelWithDebInfo, got '$build_type'" ;;
esac

say() { echo "setup: $*"; }
mapfile -t packages < <(sed -e 's/#.*//' "$root/deploy/debian-packages.txt" | awk 'NF {print $1}')
(( ${#packages[@]} > 0 )) || l2f_die "no package names in $root/deploy/debian-packages.txt"
if (( list_only )); then
  printf '%s\n' "${packages[@]}"
  exit 0
fi
mkdir -p "$build"

# 1. Packages. dpkg-query exits 1 when any named package is unknown to dpkg (every package on a
# fresh machine): that is its answer, not a failure, so its status is not this script's.
say "checking ${#packages[@]} Debian packages"
command -v dpkg-query >/dev/null || l2f_die "dpkg-query not found: not a Debian system? Install by hand: ${packages[*]}"
installed="$(dpkg-query -W -f='${Package} ${Status}\n' "${packages[@]}" 2>/dev/null || true)"
# Matched in the shell (no process per package: this runs before every deploy/train.sh).
declare -A installed_ok=()
while read -r name status; do
  if [[ "$status" == *"install ok installed"* ]]; then installed_ok["$name"]=1; fi
done <<<"$installed"
missing=()
for p in "${packages[@]}"; do
  if [[ -z "${installed_ok[$p]:-}" ]]; then missing+=("$p"); fi
done
if (( ${#missing[@]} > 0 )); then
  apt_log="$build/setup-apt.log"
  say "installing ${missing[*]} (apt log: $apt_log)"
  sudo_cmd=()
  if [[ $(id -u) -ne 0 ]]; then
    command -v sudo >/dev/null || l2f_die "not root and no sudo: as root, run apt-get install ${missing[*]}"
    sudo_cmd=(sudo)
  fi
  command -v apt-get >/dev/null || l2f_die "apt-get not found: install by hand: ${missing[*]}"
  # env inside sudo: sudo's env_reset would drop a DEBIAN_FRONTEND set before it.
  apt_status=0
  { "${sudo_cmd[@]}" apt-get update -qq &&
    "${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
  } >"$apt_log" 2>&1 || apt_status=$?
  if (( apt_status != 0 )); then
    {
      echo "setup.sh: apt-get could not install ${missing[*]} (exit status $apt_status). apt said:"
      # apt's errors and warnings with the reason line under each, each once.
      grep -E -A1 '^(E|Err|W):' "$apt_log" | grep -v '^--$' | awk '!seen[$0]++' | tail -n 12 || tail -n 12 "$apt_log"
      echo "setup.sh: whole apt output in $apt_log; with network access, run deploy/setup.sh again."
    } >&2
    exit 1
  fi
else
  say "all ${#packages[@]} packages installed"
fi

# 2. Configure: only when the folder is new or the options changed; a changed CMakeLists.txt or a
# new source file is picked up by the build step itself (globs use CONFIGURE_DEPENDS). Ninja for
# a new folder (its no-op build takes milliseconds); an existing folder keeps its generator.
jobs=$(nproc 2>/dev/null || echo 2)
log="$build/setup.log"
options="-DCMAKE_BUILD_TYPE=$build_type -DL2F_NATIVE=$native -DL2F_SANITIZE=$sanitize ${L2F_CMAKE_ARGS:-}"
generator=()
[[ -f "$build/CMakeCache.txt" ]] || generator=(-G Ninja)
if [[ ! -f "$build/CMakeCache.txt" || "$(cat "$build/.l2f-setup-options" 2>/dev/null)" != "$options" ]]; then
  say "configuring $build ($build_type, native $native${sanitize:+, sanitize $sanitize}); log: $log"
  configure_status=0
  # shellcheck disable=SC2086
  cmake -S "$root" -B "$build" "${generator[@]}" $options >"$log" 2>&1 || configure_status=$?
  if (( configure_status != 0 )); then
    { echo "setup.sh: CMake could not configure $build (exit status $configure_status):"; tail -n 25 "$log"
      echo "setup.sh: whole output in $log"; } >&2
    exit 1
  fi
  echo "$options" >"$build/.l2f-setup-options"
else
  say "$build is configured"
  : >"$log"
fi
(( do_build )) || exit 0

# 3. Build, with the [done/total] count of the build tool: in place on a terminal, a line each
# tenth otherwise; every line of the build goes to the log.
show_progress() {
  local line tenth last=-1 total=0 tty=0 n
  [[ -t 1 ]] && tty=1
  while IFS= read -r line; do
    printf '%s\n' "$line" >&3
    if [[ "$line" =~ ^\[([0-9]+)/([0-9]+)\] ]]; then
      n=${BASH_REMATCH[1]} total=${BASH_REMATCH[2]}
    elif [[ "$line" =~ ^\[\ *([0-9]+)%\] ]]; then
      n=${BASH_REMATCH[1]} total=100
    else
      continue
    fi
    if (( tty )); then
      printf '\rsetup: building [%d/%d]' "$n" "$total"
    elif (( (tenth = n * 10 / total) != last )); then
      last=$tenth
      say "building [$n/$total]"
    fi
  done
  (( tty && total > 0 )) && printf '\n'
  return 0
}
say "building with $jobs jobs; log: $log"
started=$SECONDS
status_file="$build/.l2f-build-status"
exec 3>>"$log"
{ build_status=0; cmake --build "$build" -j "$jobs" 2>&1 || build_status=$?; echo "$build_status" >"$status_file"; } \
  | show_progress
exec 3>&-
build_status="$(cat "$status_file")"
if [[ "$build_status" != 0 ]]; then
  { echo "setup.sh: the build failed (exit status $build_status); its errors:"
    grep -E -A3 'error|Error|FAILED' "$log" | head -n 40 || tail -n 40 "$log"
    echo "setup.sh: whole build output in $log"; } >&2
  exit 1
fi
if grep -q 'no work to do' "$log"; then
  say "build is up to date"
else
  say "built in $((SECONDS - started)) s"
fi
