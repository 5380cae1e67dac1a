#!/usr/bin/env bash
# Fetch and prepare the OpenFOAM v1912 source tree that matches Debian's binary `openfoam` package.
#
# Why: Debian ships OpenFOAM's binaries and libraries but no headers and no wmake. The source package
# of the same version supplies the headers; wmakeLnInclude collects each library's scattered headers
# into one lnInclude/ folder per library, which is what our plugin compiles against.
#
# Usage: prepare-openfoam-source.sh CACHE_DIR
# Idempotent: a finished tree is marked with CACHE_DIR/.prepared and reused.
#
# Download: `apt-get source` through a private deb-src list (the system's apt configuration is
# not touched) whose entries apt-deb-src.sh derives from the system's own `deb` entries
# (APT_ETC, default /etc/apt: sources.list, sources.list.d/*.list and *.sources), so the source
# comes from the mirror the binaries came from.
# Offline machines: OPENFOAM_SOURCE_TARBALL=/path/openfoam_1912.200626.orig.tar.bz2 uses that
# already downloaded tarball instead of apt. The Debian tarball of the installed package's exact
# version (e.g. openfoam_1912.200626-1.debian.tar.xz) must lie next to it: it holds the hardening
# patch applied below. Both come from `apt-get source --download-only openfoam=VERSION` on a
# machine with a deb-src entry; they are copied into CACHE_DIR.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
die() { echo "prepare-openfoam-source: $*" >&2; exit 1; }

cache=${1:?usage: prepare-openfoam-source.sh CACHE_DIR}
mkdir -p "$cache"
cache=$(cd "$cache" && pwd)
stamp="$cache/.prepared"
[ -f "$stamp" ] && { cat "$stamp"; exit 0; }

version=$(dpkg-query -W -f='${Version}' openfoam 2>/dev/null || true)
[ -n "$version" ] || die "Debian package 'openfoam' is not installed (apt-get install openfoam)"
src_version=${version%+b*}   # a binNMU (+b1) is built from the unchanged source version
file_version=${src_version#*:}   # file names carry no epoch
upstream=${file_version%-*}      # 1912.200626: the orig tarball's version

if [ -n "${OPENFOAM_SOURCE_TARBALL:-}" ]; then
  orig=$OPENFOAM_SOURCE_TARBALL
  [ -f "$orig" ] || die "OPENFOAM_SOURCE_TARBALL=$orig: no such file"
  # The headers must be those of the installed binaries.
  case ${orig##*/} in
    openfoam_"$upstream".orig.tar.*) ;;
    *) die "OPENFOAM_SOURCE_TARBALL=$orig is not openfoam_$upstream.orig.tar.*, the source of the installed openfoam $version" ;;
  esac
  orig_dir=$(cd "$(dirname "$orig")" && pwd)
  debian_tar=$(compgen -G "$orig_dir/openfoam_$file_version.debian.tar.*" | head -n 1 || true)
  [ -n "$debian_tar" ] ||
    die "OPENFOAM_SOURCE_TARBALL: no $orig_dir/openfoam_$file_version.debian.tar.* next to $orig (Debian's tarball of the same source package; it holds the hardening patch this script applies)"
  echo "prepare-openfoam-source: using $orig and $debian_tar (OPENFOAM_SOURCE_TARBALL)"
  if [ "$orig_dir" != "$cache" ]; then   # tarballs of another version would be untarred too
    rm -f "$cache"/openfoam_*.orig.tar.* "$cache"/openfoam_*.debian.tar.*
    cp "$orig" "$debian_tar" "$cache/"
  fi
elif ! ls "$cache"/openfoam_*.orig.tar.* "$cache"/openfoam_*.debian.tar.* >/dev/null 2>&1; then
  # A private deb-src list, so the system's apt configuration is left untouched; its entries are
  # those of the system's deb entries, so no mirror is named here.
  apt_dir="$cache/apt"
  mkdir -p "$apt_dir/lists/partial"
  bash "$here/apt-deb-src.sh" > "$apt_dir/sources.list" ||
    die "no deb-src entry could be derived (see above); on an offline machine set OPENFOAM_SOURCE_TARBALL (see this script's header)"
  apt_opts=(-o "Dir::Etc::sourcelist=$apt_dir/sources.list" -o Dir::Etc::sourceparts=/nonexistent
            -o "Dir::State::Lists=$apt_dir/lists")
  echo "prepare-openfoam-source: downloading the source of openfoam $version (about 45 MB)"
  apt-get "${apt_opts[@]}" update -qq 2>&1 | grep -v unsandboxed || true
  (cd "$cache" && apt-get "${apt_opts[@]}" source --download-only -qq "openfoam=$src_version" 2>&1 | grep -v unsandboxed || true)
fi
ls "$cache"/openfoam_*.orig.tar.* >/dev/null 2>&1 ||
  die "no openfoam_$upstream.orig.tar.* in $cache: apt-get source openfoam=$src_version failed (deb-src list: $cache/apt/sources.list); offline, set OPENFOAM_SOURCE_TARBALL (see this script's header)"
ls "$cache"/openfoam_*.debian.tar.* >/dev/null 2>&1 ||
  die "no openfoam_$file_version.debian.tar.* in $cache (it holds Debian's hardening patch): apt-get source openfoam=$src_version failed; offline, set OPENFOAM_SOURCE_TARBALL (see this script's header)"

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
