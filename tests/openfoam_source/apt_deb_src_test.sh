#!/usr/bin/env bash
# Tests of openfoam/apt-deb-src.sh, the deb-src list derivation of prepare-openfoam-source.sh, on
# fake apt roots (made-up hosts): one-line and deb822 files, options, disabled stanzas, comments,
# ignored file names, and the error when no usable deb entry exists. No network, no root.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
derive=$here/../../openfoam/apt-deb-src.sh
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }
pass() { echo "ok: $*"; }

# 1. Both formats: exactly the expected lines, in apt's reading order.
root=$here/apt_root
if bash "$derive" "$root" >"$tmp/out" 2>"$tmp/err" && diff -u "$root/expected.txt" "$tmp/out"; then
  pass "fixture apt root (argument)"
else
  fail "fixture apt root (argument)"; cat "$tmp/err" >&2
fi

# 2. The same through APT_ETC, as prepare-openfoam-source.sh passes it on.
if APT_ETC=$root bash "$derive" >"$tmp/out" 2>"$tmp/err" && diff -u "$root/expected.txt" "$tmp/out"; then
  pass "fixture apt root (APT_ETC)"
else
  fail "fixture apt root (APT_ETC)"; cat "$tmp/err" >&2
fi

# 3. No usable entry: exit non-zero, and the message names the files looked for and read.
root=$here/apt_root_unusable
if bash "$derive" "$root" >"$tmp/out" 2>"$tmp/err"; then
  fail "unusable apt root: exit 0"
else
  before=$failures
  for want in "no usable 'deb' entry" "$root/sources.list, $root/sources.list.d/*.list" \
              "$root/sources.list.d/*.sources" \
              "files read: $root/sources.list $root/sources.list.d/off.sources"; do
    grep -qF -- "$want" "$tmp/err" || fail "unusable apt root: message lacks '$want'"
  done
  [ ! -s "$tmp/out" ] || fail "unusable apt root: printed lines on stdout"
  [ "$failures" -ne "$before" ] || pass "unusable apt root"
fi

# 4. No apt configuration at all.
if bash "$derive" "$tmp/nothing" >"$tmp/out" 2>"$tmp/err"; then
  fail "missing apt root: exit 0"
elif grep -qF "$tmp/nothing/sources.list.d/*.sources" "$tmp/err" &&
     grep -qF "none of these files exists" "$tmp/err"; then
  pass "missing apt root"
else
  fail "missing apt root: message"; cat "$tmp/err" >&2
fi

# 5. An embedded Signed-By key cannot go into a one-line entry: dropped with a warning, the rest
#    of the stanza kept (and other fields such as Check-Valid-Until carried over).
mkdir -p "$tmp/embedded/sources.list.d"
cat >"$tmp/embedded/sources.list.d/k.sources" <<'EOF'
Types: deb
URIs: http://keyed.example.org/debian
Suites: bookworm
Components: main
Check-Valid-Until: no
Signed-By:
 -----BEGIN PGP PUBLIC KEY BLOCK-----
 .
 bWFkZS11cCBrZXk=
 -----END PGP PUBLIC KEY BLOCK-----
EOF
if bash "$derive" "$tmp/embedded" >"$tmp/out" 2>"$tmp/err" &&
   [ "$(cat "$tmp/out")" = "deb-src [check-valid-until=no] http://keyed.example.org/debian bookworm main" ] &&
   grep -qF "embedded Signed-By key" "$tmp/err"; then
  pass "embedded Signed-By key"
else
  fail "embedded Signed-By key"; cat "$tmp/out" "$tmp/err" >&2
fi

[ "$failures" -eq 0 ] || { echo "$failures failure(s)" >&2; exit 1; }
echo "all apt-deb-src tests passed"
