#!/usr/bin/env bash
# Sets up every environment the tests use, idempotently, outside the repository:
#   system packages         Mesa EGL (headless Workbench renders), Chromium (report), debootstrap
#   $CACHE/venv-core        numpy 2 + test tools (scipy, tslearn) for the pure-numpy core
#   $CACHE/venv-core-np126  the same with numpy 1.26 (what Blender's own builds bundle)
#   $CACHE/venv-bpy-<ver>   the PyPI bpy module (embedded Blender) at 4.2.0, 4.5.x, 5.0.1
#   $CACHE/trixie           a Debian trixie chroot with the real blender 4.3.2 binary (and
#                           python3-numba 0.61.2: the compiled DTW with the system Python)
# Usage: tools/setup_env.sh [system] [core] [bpy] [chroot]   (default: all)
set -euo pipefail
CACHE="${AVERAGE_ACTIONS_CACHE:-$HOME/.cache/average-actions}"
PY="${PYTHON:-python3.11}"
BPY_VERSIONS="${BPY_VERSIONS:-4.2.0 4.5.4 5.0.1}"
mkdir -p "$CACHE"
what="${*:-system core bpy chroot}"

log() { echo "[setup] $*" >&2; }

make_venv() {  # make_venv DIR PACKAGES...
  local dir="$1"; shift
  local stamp="$dir/.installed"
  local want="$*"
  if [[ -f "$stamp" && "$(cat "$stamp")" == "$want" ]]; then
    log "$dir ready"; return
  fi
  log "creating $dir ($want)"
  rm -rf "$dir"
  "$PY" -m venv "$dir"
  "$dir/bin/python" -m pip install -q "$@"
  echo "$want" > "$stamp"
}

SYSTEM_PACKAGES="libegl1 libegl-mesa0 libgl1-mesa-dri libxkbcommon0 libsm6 libxi6 libxxf86vm1 libxfixes3 libxrender1 chromium debootstrap"
if [[ "$what" == *system* ]]; then
  missing=$(dpkg-query -W -f='${Package} ${Status}\n' $SYSTEM_PACKAGES 2>/dev/null | grep -c "install ok installed" || true)
  if [[ "$missing" -lt $(echo $SYSTEM_PACKAGES | wc -w) ]]; then
    log "installing system packages: $SYSTEM_PACKAGES"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $SYSTEM_PACKAGES >"$CACHE/apt.log" 2>&1 \
      || { cat "$CACHE/apt.log" >&2; exit 1; }
  else
    log "system packages ready"
  fi
fi

if [[ "$what" == *core* ]]; then
  make_venv "$CACHE/venv-core" "numpy>=2" scipy pytest "tslearn==0.6.3" numba hypothesis "dask[distributed]"
  make_venv "$CACHE/venv-core-np126" "numpy==1.26.4" "scipy<1.14" pytest "tslearn==0.6.3" numba hypothesis "dask[distributed]"
fi

if [[ "$what" == *bpy* ]]; then
  for v in $BPY_VERSIONS; do
    make_venv "$CACHE/venv-bpy-$v" "bpy==$v" pytest scipy
  done
fi

if [[ "$what" == *chroot* ]]; then
  root="$CACHE/trixie"
  CHROOT_PACKAGES="blender python3-numpy python3-numba libegl1 libegl-mesa0 libgl1-mesa-dri xvfb xauth"
  if [[ -x "$root/usr/bin/blender" && -f "$root/.installed" && "$(cat "$root/.installed")" == "$CHROOT_PACKAGES" ]]; then
    log "$root ready"
  else
    if ! command -v debootstrap >/dev/null; then
      apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null
    fi
    if [[ ! -x "$root/usr/bin/apt-get" ]]; then
      rm -rf "$root"
      log "debootstrap trixie into $root"
      debootstrap --variant=minbase trixie "$root" >"$CACHE/debootstrap.log" 2>&1
    fi
    log "installing blender in the chroot"
    for m in proc sys dev; do mountpoint -q "$root/$m" || mount --bind "/$m" "$root/$m"; done
    chroot "$root" /usr/bin/env DEBIAN_FRONTEND=noninteractive apt-get update -qq
    chroot "$root" /usr/bin/env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
      --no-install-recommends $CHROOT_PACKAGES >"$CACHE/chroot-apt.log" 2>&1 \
      || { tail -20 "$CACHE/chroot-apt.log" >&2; exit 1; }
    echo "$CHROOT_PACKAGES" > "$root/.installed"
  fi
fi
log "done"
