#!/usr/bin/env bash
# Print one `deb-src` line for every `deb` entry of an apt configuration.
#
# Why: prepare-openfoam-source.sh fetches OpenFOAM's Debian source package through a private
# deb-src list. Deriving that list from the mirrors the system already uses (instead of naming a
# mirror here) keeps it working behind local mirrors, proxies and snapshot archives, and keeps
# host names out of the repository.
#
# Usage: apt-deb-src.sh [APT_ETC]     (or APT_ETC=... apt-deb-src.sh; default /etc/apt)
# Reads, in apt's order: APT_ETC/sources.list (one-line format), then APT_ETC/sources.list.d/*.list
# (one-line) and *.sources (deb822), sorted by name. Writes nothing; the lines go to stdout:
#   one-line `deb [opts] URI SUITE COMP...`    -> `deb-src [opts] URI SUITE COMP...`
#   deb822 stanza with Types: deb               -> one line per URI x suite
# Repository options are kept (signed-by, trusted, check-valid-until, ...: they matter for the
# source indices too, e.g. so apt still verifies the signature); the binary-only ones
# (arch, lang, target) are dropped. `Enabled: no` stanzas, comments and existing deb-src entries
# are skipped; duplicate lines are printed once.
# Exit 1 with a message naming the files looked at when no usable deb entry exists.
set -euo pipefail

root=${1:-${APT_ETC:-/etc/apt}}
root=${root%/}
me=apt-deb-src
export LC_COLLATE=C   # sources.list.d/ in byte order, as apt reads it, whatever the caller's locale

lines=()     # the deb-src lines, in order
w=()         # words() result
read_files=()

# Options of a one-line entry or fields of a deb822 stanza that describe packages, not the
# repository: meaningless (arch) or rejected (target) for deb-src.
binary_only() {
  case $1 in
    arch | arch+ | arch- | lang | lang+ | lang- | target | target+ | target- | architectures | \
      architectures-add | architectures-remove | languages | languages-add | languages-remove | \
      targets | targets-add | targets-remove) return 0 ;;
  esac
  return 1
}

words() {  # VALUE -> its whitespace-separated words (newlines too) into the array `w`, no globbing
  w=()
  read -r -d '' -a w <<<"$1" || true
}

emit() {  # OPTIONS URI SUITE COMPONENTS  (OPTIONS and COMPONENTS may be empty)
  local line="deb-src"
  [ -n "$1" ] && line+=" [$1]"
  line+=" $2 $3"
  [ -n "$4" ] && line+=" $4"
  lines+=("$line")
}

parse_one_line() {  # FILE
  local file=$1 line type rest opts kept opt uri suite comps
  while IFS= read -r line || [ -n "$line" ]; do
    line=${line%$'\r'}
    line=${line%%#*}   # apt, too, ends the line at the first '#'
    read -r type rest <<<"$line" || true
    [ "$type" = deb ] || continue
    kept=
    if [[ $rest == \[* ]]; then
      [[ $rest == *\]* ]] || { echo "$me: $file: unclosed '[' ignored: $line" >&2; continue; }
      opts=${rest#\[}
      opts=${opts%%\]*}
      rest=${rest#*\]}
      for opt in $opts; do
        binary_only "${opt%%=*}" || kept+="${kept:+ }$opt"
      done
    fi
    read -r uri suite comps <<<"$rest" || true
    [ -n "${suite:-}" ] || { echo "$me: $file: entry without URI or suite ignored: $line" >&2; continue; }
    emit "$kept" "$uri" "$suite" "${comps:-}"
  done <"$file"
}

# deb822 (sources.list(5)): stanzas of `Field: value` lines separated by blank lines; a line
# starting with a space or tab continues the previous field; field names are case-insensitive.
declare -A field=()
flush_stanza() {  # FILE
  local file=$1 types comps opts key value uri suite uris=() suites=()
  if [ ${#field[@]} -eq 0 ]; then return; fi
  words "${field[types]:-}"; types=" ${w[*]} "
  words "${field[enabled]:-yes}"
  case ${w[*],,} in
    no | false | off | without | disable | 0) field=(); return ;;
  esac
  if [[ $types != *" deb "* ]]; then field=(); return; fi
  words "${field[uris]:-}"; uris=("${w[@]}")
  words "${field[suites]:-}"; suites=("${w[@]}")
  words "${field[components]:-}"; comps="${w[*]}"
  if [ ${#uris[@]} -eq 0 ] || [ ${#suites[@]} -eq 0 ]; then
    echo "$me: $file: deb stanza without URIs or Suites ignored" >&2
    field=()
    return
  fi
  opts=
  for key in $(printf '%s\n' "${!field[@]}" | sort); do
    case $key in types | uris | suites | components | enabled) continue ;; esac
    binary_only "$key" && continue
    value=${field[$key]}
    if [ "$key" = signed-by ] && [[ $value == *-----BEGIN* ]]; then
      # An embedded key cannot be written as a one-line option; apt then falls back to its
      # trusted keyrings (trusted.gpg.d), which may or may not hold this repository's key.
      echo "$me: $file: embedded Signed-By key cannot be carried into a one-line deb-src entry; dropped" >&2
      continue
    fi
    words "$value"
    value="${w[*]}"
    opts+="${opts:+ }$key=${value// /,}"   # a list becomes a comma-separated option value
  done
  for uri in "${uris[@]}"; do
    for suite in "${suites[@]}"; do
      emit "$opts" "$uri" "$suite" "$comps"
    done
  done
  field=()
}

# shellcheck disable=SC2094  # FILE is only named in messages, never written
parse_deb822() {  # FILE
  local file=$1 line key=
  field=()
  while IFS= read -r line || [ -n "$line" ]; do
    line=${line%$'\r'}
    if [[ $line == \#* ]]; then continue; fi
    if [[ -z ${line//[[:space:]]/} ]]; then flush_stanza "$file"; key=; continue; fi
    if [[ $line == [[:space:]]* ]]; then
      [ -n "$key" ] && field[$key]+=$'\n'"$line"
      continue
    fi
    [[ $line == *:* ]] || { echo "$me: $file: not a 'Field: value' line, ignored: $line" >&2; continue; }
    key=${line%%:*}
    key=${key,,}
    key=${key//[[:space:]]/}
    field[$key]=${line#*:}
  done <"$file"
  flush_stanza "$file"
}

if [ -f "$root/sources.list" ]; then
  read_files+=("$root/sources.list")
  parse_one_line "$root/sources.list"
fi
if [ -d "$root/sources.list.d" ]; then
  for f in "$root"/sources.list.d/*; do
    [ -f "$f" ] || continue
    # apt ignores names with other characters (editor backups, dpkg leftovers): so do we.
    [[ ${f##*/} =~ ^[A-Za-z0-9_.-]+$ ]] || continue
    case $f in
      *.list) read_files+=("$f"); parse_one_line "$f" ;;
      *.sources) read_files+=("$f"); parse_deb822 "$f" ;;
    esac
  done
fi

if [ ${#lines[@]} -eq 0 ]; then
  {
    echo "$me: no usable 'deb' entry (type deb with a URI and a suite; deb822: not 'Enabled: no') in"
    echo "  $root/sources.list, $root/sources.list.d/*.list (one-line format),"
    echo "  $root/sources.list.d/*.sources (deb822 format)"
    if [ ${#read_files[@]} -eq 0 ]; then
      echo "  none of these files exists"
    else
      echo "  files read: ${read_files[*]}"
    fi
    echo "  Configure apt with a Debian mirror, or set OPENFOAM_SOURCE_TARBALL to an already downloaded"
    echo "  source (see openfoam/prepare-openfoam-source.sh)."
  } >&2
  exit 1
fi
printf '%s\n' "${lines[@]}" | awk '!seen[$0]++'
