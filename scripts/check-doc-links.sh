#!/usr/bin/env bash
# Checks every relative markdown link in README.md and docs/*.md: the target file must exist and a
# `#anchor` into a markdown file must name one of its headings (GitHub's heading slugs). Links with
# a scheme (https:, mailto:, ...) are not checked. Links inside fenced code blocks and inline code
# spans are ignored. Prints each broken link as FILE:LINE: TARGET (why) and exits 1 if any.
# The same check runs in `cargo test` as tests/docs_links.rs.
set -euo pipefail
cd "$(dirname "$0")/.."

files=(README.md)
for f in docs/*.md; do [ -e "$f" ] && files+=("$f"); done

# The GitHub slugs of a markdown file's headings, one a line (duplicates get -1, -2, ...).
slugs() {
  awk '
    /^ ? ? ?(```|~~~)/ { fence = !fence; next }
    fence { next }
    /^#+ / && match($0, /^#+/) && RLENGTH <= 6 {
      h = $0
      sub(/^#+[ ]+/, "", h); sub(/[ ]+#+[ ]*$/, "", h); sub(/[ ]+$/, "", h)
      h = tolower(h)
      s = ""
      for (i = 1; i <= length(h); i++) {
        c = substr(h, i, 1)
        if (c ~ /[a-z0-9_-]/) s = s c
        else if (c == " ") s = s "-"
        else if (c >= "\200") s = s c           # non-ASCII (UTF-8 bytes) kept, as GitHub keeps letters
      }
      if (s in seen) { n = seen[s]; seen[s] = n + 1; print s "-" n } else { seen[s] = 1; print s }
    }
  ' "$1"
}

# Each link target of a markdown file as LINE<TAB>TARGET.
links() {
  awk '
    /^ ? ? ?(```|~~~)/ { fence = !fence; next }
    fence { next }
    {
      line = $0
      gsub(/`[^`]*`/, "", line)                          # inline code spans
      if (match(line, /^ ? ? ?\[[^]]+\]:[ ]*[^ ]+/)) {    # reference definitions
        t = substr(line, RSTART, RLENGTH); sub(/^[^]]*\]:[ ]*/, "", t)
        gsub(/^<|>$/, "", t); print NR "\t" t
        next
      }
      while (match(line, /\]\([^)]*\)/)) {
        t = substr(line, RSTART + 2, RLENGTH - 3)
        line = substr(line, RSTART + RLENGTH)
        sub(/^[ ]+/, "", t)
        if (t ~ /^</) { sub(/^</, "", t); sub(/>.*$/, "", t) } else { sub(/[ ].*$/, "", t) }
        print NR "\t" t
      }
    }
  ' "$1"
}

# %XX escapes decoded.
urldecode() { printf '%b' "${1//%/\\x}"; }

broken=0
for f in "${files[@]}"; do
  dir=$(dirname "$f")
  while IFS=$'\t' read -r line target; do
    [ -n "$target" ] || continue
    case "$target" in *://* | mailto:* | tel:* | data:*) continue ;; esac
    path=${target%%#*}
    anchor=""
    [[ "$target" == *"#"* ]] && anchor=${target#*#}
    path=$(urldecode "$path")
    if [ -z "$path" ]; then
      resolved=$f
    elif [[ "$path" == /* ]]; then
      resolved=.$path                                   # repository-root-relative, as GitHub
    else
      resolved=$dir/$path
    fi
    if [ ! -e "$resolved" ]; then
      echo "$f:$line: $target (no such file: $resolved)"
      broken=$((broken + 1))
      continue
    fi
    if [ -n "$anchor" ] && [[ "$resolved" == *.md ]] && [ -f "$resolved" ]; then
      anchor=$(urldecode "$anchor")
      if ! slugs "$resolved" | grep -qxF -- "${anchor,,}"; then
        echo "$f:$line: $target (no heading #$anchor in $resolved)"
        broken=$((broken + 1))
      fi
    fi
  done < <(links "$f")
done

if [ "$broken" -gt 0 ]; then
  echo "$broken broken link(s)" >&2
  exit 1
fi
echo "doc links ok (${#files[@]} files)"
