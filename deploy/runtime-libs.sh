#!/usr/bin/env bash
# Copies the shared libraries that BINARIES load, and that no package of the
# base image provides, into DEST (the image's runtime stage then needs no
# packages of its own: no apt lists, no -dev files, no compilers, and none of
# what the runtime packages pull in that the binaries never load).
#   runtime-libs.sh BASE_PACKAGES DEST BINARY...
# BASE_PACKAGES: the base image's packages, one per line (dpkg-query -W).
set -euo pipefail
base_list=$1
dest=$2
shift 2
mkdir -p "$dest"
declare -A base
while read -r p; do base[$p]=1; done <"$base_list"

owner() {  # the package that installed a file, by either path of a merged /usr
  local path=$1 found
  for candidate in "$path" "${path#/usr}" "/usr$path"; do
    found=$(dpkg-query -S "$candidate" 2>/dev/null | head -n1 | cut -d: -f1) && [[ -n $found ]] && break
  done
  echo "${found:-}"
}

copied=0
bytes=0
while read -r soname path; do
  package=$(owner "$(readlink -f "$path")")
  [[ -n $package && -n ${base[$package]:-} ]] && continue
  cp -L "$path" "$dest/$soname"
  copied=$((copied + 1))
  bytes=$((bytes + $(stat -c %s "$dest/$soname")))
done < <(ldd "$@" | awk '$2 == "=>" && $3 ~ /^\// {print $1, $3}' | sort -u -k1,1)
if ldd "$@" | grep -q "not found"; then
  echo "runtime-libs.sh: unresolved libraries: $(ldd "$@" | grep "not found" | sort -u | tr '\n' ' ')" >&2
  exit 1
fi
echo "runtime-libs.sh: $copied libraries, $((bytes >> 20)) MiB, into $dest"
