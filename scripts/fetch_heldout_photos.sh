#!/usr/bin/env bash
# The held-out photographs of the real-image study: OpenCV's right01..right14.jpg (right10 is not shipped), the
# right camera of the stereo rig whose left camera took left01..left14 (mvtb-data), the same board. OpenCV's
# sample data (Apache-2.0), as Debian ships it in the package opencv-doc. `apt-get download` needs no root; the
# 95 MB package is unpacked in a temporary folder and only the 13 photographs (about 0.4 MB) are kept.
# Usage: scripts/fetch_heldout_photos.sh DIR   (writes DIR/right01.jpg ..., atomically: DIR appears complete)
set -euo pipefail
dest=${1:?usage: fetch_heldout_photos.sh DIR}
dest=${dest%/}
SUMS_FILE=$(mktemp "${TMPDIR:-/tmp}/heldout-sums.XXXXXX")
trap 'rm -f "$SUMS_FILE"' EXIT
cat > "$SUMS_FILE" <<'SUMS'
94a160342fade4d0c4d2e94b8cb6c1e144a6e7682389d2991257e3a28625cb2d  right01.jpg
f7819b2fcc45fdeff0cefd666a1f8bd2a5828c4d34367d7b6b6691f442bf1c42  right02.jpg
43a3cea1907be641268ea18478362ab6c459424a9d8b7265eb5fb2264fcfb894  right03.jpg
d5874ff3d948dbb673beb035dd70aef5e517119ff626ecdfd612fdd6a1eec32e  right04.jpg
9382a24af5a21a9e3ec477bd4f74011e4bb10b0cdbc7e0de3ae60b75e95d650b  right05.jpg
874b60edc8a53da477c6ee393184a1aafdc83ceaedcb4d0535f7c482d1c80e76  right06.jpg
446093eead30c8cb1e51c8d01d322907760a3a57876596a81af6bf0795e9be67  right07.jpg
5f1be870c8709fd5fc4dd578103b320018aabb4e18b8e8edaba9afbdd4d0b8f4  right08.jpg
de28e9f146f4b7de78b0e39be6682997a7428f8ec5ef4efc753415d4ff8d9d76  right09.jpg
2695e8f8e94eaef0bcfe56818090dada6dc76f53e30b77b97bea3a91080949db  right11.jpg
07489b6a334fae390954bbbddedf03a0556163e5e364820838e881ebd3f33e0d  right12.jpg
a576cc5e69668d65dd926366d103c4c77377e0cd71403e4e0fc278e335ed953c  right13.jpg
e98bbe907610e9499d704bd0fe68d4adc158b19346cbc32f4cfe8a0014b1bd62  right14.jpg
SUMS
# photographs already there and intact: nothing to download (make then sees them as new)
if [ -d "$dest" ] && [ "$(ls "$dest" | wc -l)" -eq 13 ] && ( cd "$dest" && sha256sum --quiet -c "$SUMS_FILE" ) >/dev/null 2>&1; then
  touch "$dest"/right*.jpg
  echo "fetch_heldout_photos: the 13 photographs in $dest are intact"
  exit 0
fi
if ! command -v apt-get >/dev/null || ! command -v dpkg-deb >/dev/null; then
  echo "fetch_heldout_photos: needs Debian's apt-get and dpkg-deb (the photographs come from Debian's opencv-doc)" >&2
  exit 2
fi
tmp=$(mktemp -d "${TMPDIR:-/tmp}/heldout.XXXXXX")
trap 'rm -rf "$tmp" "$SUMS_FILE"' EXIT
( cd "$tmp" && apt-get download -q opencv-doc >"$tmp/apt.log" 2>&1 ) || {
  cat "$tmp/apt.log" >&2
  echo "fetch_heldout_photos: apt-get download opencv-doc failed (as root: apt-get update first)" >&2; exit 2; }
dpkg-deb --fsys-tarfile "$tmp"/opencv-doc_*.deb | tar -x -C "$tmp" --wildcards './usr/share/doc/opencv-doc/examples/data/right[01]*.jpg' || {
  echo "fetch_heldout_photos: opencv-doc holds no examples/data/right*.jpg (another layout?)" >&2; exit 2; }
mkdir -p "$tmp/out"
cp "$tmp"/usr/share/doc/opencv-doc/examples/data/right[01]*.jpg "$tmp/out/"
n=$(ls "$tmp/out" | wc -l)
if [ "$n" -ne 13 ]; then echo "fetch_heldout_photos: expected 13 photographs, found $n" >&2; exit 2; fi
# the exact bytes the committed results were computed from (a later Debian release must ship the same files)
( cd "$tmp/out" && sha256sum --quiet -c "$SUMS_FILE" ) || {
  echo "fetch_heldout_photos: the photographs differ from the recorded ones" >&2; exit 2; }
mkdir -p "$(dirname "$dest")"
rm -rf "$dest.tmp" && mv "$tmp/out" "$dest.tmp" && rm -rf "$dest" && mv "$dest.tmp" "$dest"
echo "fetch_heldout_photos: $n photographs in $dest"
