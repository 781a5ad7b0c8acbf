#!/usr/bin/env bash
# Checks the system libraries the headless renderer needs (Mesa's software EGL). Installs them with
# apt-get when run as root; otherwise prints the exact apt-get line and fails.
set -u
pkgs=(libegl1 libegl-mesa0 libgl1-mesa-dri)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
  echo "sysdeps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq && apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null || {
    echo "sysdeps: apt-get install ${missing[*]} failed" >&2; exit 1; }
  exit 0
fi
echo "sysdeps: missing system packages: ${missing[*]}" >&2
echo "sysdeps: run: sudo apt-get install -y --no-install-recommends ${missing[*]}" >&2
exit 1
