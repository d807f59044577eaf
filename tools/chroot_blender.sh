#!/usr/bin/env bash
# Run the real Blender binary of the Debian chroot made by `tools/setup_env.sh chroot`.
# Mounts /proc, /sys and /dev into the chroot when they are not mounted yet (idempotent).
# Usage: tools/chroot_blender.sh [-C DIR] BLENDER_ARGS...
#   -C DIR   working directory inside the chroot (default /)
# The environment is passed through (e.g. BLENDER_USER_RESOURCES).
set -euo pipefail
CACHE="${AVERAGE_ACTIONS_CACHE:-$HOME/.cache/average-actions}"
CHROOT="${AVERAGE_ACTIONS_CHROOT:-$CACHE/trixie}"
cwd=/
if [[ "${1:-}" == "-C" ]]; then cwd="$2"; shift 2; fi
if [[ ! -x "$CHROOT/usr/bin/blender" ]]; then
  echo "chroot_blender: no Blender in $CHROOT (run tools/setup_env.sh chroot)" >&2
  exit 127
fi
for m in proc sys dev; do
  mountpoint -q "$CHROOT/$m" || mount --bind "/$m" "$CHROOT/$m"
done
exec chroot "$CHROOT" /bin/sh -c 'cd "$0" && exec /usr/bin/blender "$@"' "$cwd" "$@"
