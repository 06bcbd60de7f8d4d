#!/usr/bin/env bash
# Writes tethersim(1) from the binary itself: its --help, each subcommand's
# --help and the case-key table of `tethersim keys`, so the page never
# drifts from the program.
#   scripts/make_manpage.sh TETHERSIM OUT.1
set -euo pipefail
bin="$1" out="$2"
help() { "$bin" "$@" --help | sed "s|$bin|tethersim|g"; }
# roff: backslashes, leading dots and quotes, and hyphens that are minus signs.
esc() { sed -e 's/\\/\\e/g' -e "s/^\([.']\)/\\\\\&\1/" -e 's/-/\\-/g'; }
version="$("$bin" --version)"
top="$(help)"
subs=$(printf '%s\n' "$top" | awk '/^Subcommands:/{on=1; next} on && /^  [a-z]/{print $1}')
{
  echo ".TH TETHERSIM 1 \"\" \"tethersim $version\" \"User Commands\""
  echo ".SH NAME"
  printf 'tethersim \\- %s\n' "$(printf '%s\n' "$top" | sed -n '1{s/^tethersim: //; p}' | esc)"
  echo ".SH SYNOPSIS"
  for s in $subs; do
    echo ".br"
    help "$s" | sed -n 's/^Usage: //p' | esc | sed 's/^/.B /'
  done
  echo ".SH DESCRIPTION"
  echo ".nf"
  printf '%s\n' "$top" | sed -n '/^Usage:/,$p' | esc
  echo ".fi"
  echo ".SH COMMANDS"
  for s in $subs; do
    echo ".SS $s"
    echo ".nf"
    help "$s" | esc
    echo ".fi"
  done
  echo ".SH CASE KEYS"
  echo "Every key of a case file, as \\fBtethersim keys\\fR prints it: unit, range, default."
  "$bin" keys | tail -n +3 | while IFS='|' read -r _ key unit range def meaning _; do
    key="${key//\`/}"; def="${def//\*\*/}"
    echo ".TP"
    printf '.B %s\n' "$(echo $key | esc)"
    printf '%s [%s; %s; default %s]\n' "$(echo $meaning | esc)" "$(echo $unit | esc)" "$(echo $range | esc)" \
      "$(echo $def | esc)"
  done
  echo ".SH SEE ALSO"
  echo "The README (/usr/share/doc/tethersim/README.md in the package) and the shipped cases under /usr/share/tethersim/cases."
} > "$out"
