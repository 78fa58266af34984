#!/usr/bin/env bash
# Copies the shared libraries that PROGRAMs load into DEST, leaving out those of Debian's
# "required" packages (libc6, libstdc++6, zlib1g, ...), which every Debian image has, and
# writes DEST/PACKAGES: the Debian package and version each copied library came from.
#
# deploy/Dockerfile's run stages use this instead of `apt-get install` of the same packages:
# their Depends pull in far more than the programs load (OpenImageIO's brings Mesa and LLVM,
# about 500 MB; bench/results/container_image.md has both sizes).
# Usage: deploy/runtime-libraries.sh DEST PROGRAM...
set -euo pipefail
if [[ $# -lt 2 ]]; then
  echo "usage: $0 DEST PROGRAM..." >&2
  exit 2
fi
dest=$1
shift
if ldd "$@" | grep -q "not found"; then
  ldd "$@" | grep "not found" >&2
  echo "runtime-libraries: a library above is missing" >&2
  exit 1
fi
mkdir -p "$dest"
: >"$dest/PACKAGES.unsorted"
for library in $(ldd "$@" | awk '$2 == "=>" && $3 ~ /^\// { print $3 }' | sort -u); do
  # With merged /usr, ldd may name /lib/... where dpkg recorded /usr/lib/... or the reverse.
  owner=""
  for candidate in "$library" "/usr$library" "${library#/usr}" "$(realpath "$library")"; do
    if owner=$(dpkg -S "$candidate" 2>/dev/null); then break; fi
    owner=""
  done
  if [[ -z "$owner" ]]; then
    echo "runtime-libraries: no Debian package owns $library" >&2
    exit 1
  fi
  package=${owner%%:*}
  if [[ $(dpkg-query -W -f='${Priority}' "$package") == required ]]; then continue; fi
  # The file under its soname (what the loader asks for), not the symlink.
  cp -L "$library" "$dest/$(basename "$library")"
  dpkg-query -W -f='${Package} ${Version}\n' "$package" >>"$dest/PACKAGES.unsorted"
done
sort -u "$dest/PACKAGES.unsorted" >"$dest/PACKAGES"
rm "$dest/PACKAGES.unsorted"
echo "runtime-libraries: $(ls "$dest" | grep -c '\.so') libraries from $(wc -l <"$dest/PACKAGES") packages, $(du -sh "$dest" | cut -f1)"
