#!/usr/bin/env bash
# Fetch and prepare the OpenFOAM v1912 source tree that matches Debian's binary `openfoam` package.
#
# Why: Debian ships OpenFOAM's binaries and libraries but no headers and no wmake. The source package
# of the same version supplies the headers; wmakeLnInclude collects each library's scattered headers
# into one lnInclude/ folder per library, which is what our plugin compiles against.
#
# Usage: prepare-openfoam-source.sh CACHE_DIR
# Idempotent: a finished tree is marked with CACHE_DIR/.prepared and reused.
set -euo pipefail

cache=${1:?usage: prepare-openfoam-source.sh CACHE_DIR}
mkdir -p "$cache"
cache=$(cd "$cache" && pwd)
stamp="$cache/.prepared"
[ -f "$stamp" ] && { cat "$stamp"; exit 0; }

version=$(dpkg-query -W -f='${Version}' openfoam 2>/dev/null || true)
[ -n "$version" ] || { echo "prepare-openfoam-source: Debian package 'openfoam' is not installed (apt-get install openfoam)" >&2; exit 1; }

# A private deb-src list, so the system's apt configuration is left untouched.
apt_dir="$cache/apt"
mkdir -p "$apt_dir/lists/partial"
echo 'deb-src http://deb.debian.org/debian bookworm main' > "$apt_dir/sources.list"
apt_opts=(-o "Dir::Etc::sourcelist=$apt_dir/sources.list" -o Dir::Etc::sourceparts=/nonexistent
          -o "Dir::State::Lists=$apt_dir/lists")
echo "prepare-openfoam-source: downloading the source of openfoam $version (about 45 MB)"
apt-get "${apt_opts[@]}" update -qq 2>&1 | grep -v unsandboxed || true
src_version=${version%+b*}   # a binNMU (+b1) is built from the unchanged source version
ls "$cache"/openfoam_*.orig.tar.* >/dev/null 2>&1 ||
  (cd "$cache" && apt-get "${apt_opts[@]}" source --download-only -qq "openfoam=$src_version" 2>&1 | grep -v unsandboxed || true)

cd "$cache"
rm -rf "$cache"/openfoam-OpenFOAM-v1912*/ "$cache/debian"   # a half-prepared tree from a killed run
tar xf openfoam_*.orig.tar.*
tar xf openfoam_*.debian.tar.*
src=$(ls -d "$cache"/openfoam-OpenFOAM-v1912*/ | head -n 1)
src=${src%/}
# Debian builds with its hardening patch: apply it so our flags and headers match the binaries.
(cd "$src" && patch -p1 -s < "$cache/debian/patches/30_hardening.patch")

export WM_PROJECT_DIR="$src"
export PATH="$src/wmake:$PATH"
for lib in OpenFOAM OSspecific/POSIX finiteVolume meshTools dynamicMesh dynamicFvMesh fileFormats \
           surfMesh overset functionObjects/forces functionObjects/field sampling \
           transportModels/incompressible transportModels TurbulenceModels/turbulenceModels \
           TurbulenceModels/incompressible; do
  (cd "$src/src/$lib" && "$src/wmake/wmakeLnInclude" -silent . >/dev/null 2>&1)
done
echo "$src" > "$stamp"
echo "$src"
