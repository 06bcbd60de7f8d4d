#!/usr/bin/env bash
# Writes the bash completion of tethersim from the binary itself: the
# subcommands and options of its --help, the case keys of `tethersim keys`.
#   scripts/make_completion.sh TETHERSIM OUT
set -euo pipefail
bin="$1" out="$2"
subs=$("$bin" --help | awk '/^Subcommands:/{on=1; next} on && /^  [a-z]/{print $1}')
opts() { "$bin" "$1" --help | awk '/^Options:/{on=1; next} /^[A-Z]/{on=0} on && /^ +-/{print $1}' | tr ',' ' '; }
keys=$("$bin" keys | tail -n +3 | awk -F'|' '{gsub(/[` ]/, "", $2); print $2 "="}' | tr '\n' ' ')
{
  echo "# bash completion for tethersim, generated from its help by scripts/make_completion.sh."
  echo "_tethersim() {"
  echo "  local cur=\"\${COMP_WORDS[COMP_CWORD]}\" prev=\"\${COMP_WORDS[COMP_CWORD-1]}\""
  echo "  local subcommands=\"$(echo $subs)\""
  echo "  local keys=\"$keys\""
  echo "  if (( COMP_CWORD == 1 )); then"
  echo "    COMPREPLY=(\$(compgen -W \"\$subcommands --help --version\" -- \"\$cur\")); return"
  echo "  fi"
  echo "  case \"\$prev\" in"
  echo "    --set) compopt -o nospace 2>/dev/null; COMPREPLY=(\$(compgen -W \"\$keys\" -- \"\$cur\")); return ;;"
  echo "    -o|--output) COMPREPLY=(\$(compgen -f -X '!*.h5' -- \"\$cur\") \$(compgen -d -- \"\$cur\")); return ;;"
  echo "  esac"
  echo "  local opts=\"\" files='!*.toml'"
  echo "  case \"\${COMP_WORDS[1]}\" in"
  for s in $subs; do
    echo "    $s) opts=\"$(echo $(opts "$s"))\" ;;"
  done
  echo "  esac"
  echo "  [[ \${COMP_WORDS[1]} == merge ]] && files='!*.h5'"
  echo "  if [[ \$cur == -* ]]; then"
  echo "    COMPREPLY=(\$(compgen -W \"\$opts\" -- \"\$cur\"))"
  echo "  else"
  echo "    COMPREPLY=(\$(compgen -f -X \"\$files\" -- \"\$cur\") \$(compgen -d -- \"\$cur\"))"
  echo "  fi"
  echo "}"
  echo "complete -F _tethersim tethersim"
} > "$out"
