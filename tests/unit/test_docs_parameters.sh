#!/bin/bash
# docs/parameters.md is exactly what `epsil params --markdown` prints, and it agrees with
# common/core/params.def read as text (not through the code): one table row per parameter line
# (D, I, S), one heading per SECTION, each key under its own section, each numeric default and
# range equal to the literals in params.def, and the unit of a few plain suffixes.
#   test_docs_parameters.sh EPSIL_EXE SOURCE_ROOT
set -u
epsil=$1
root=$2
doc=$root/docs/parameters.md
def=$root/common/core/params.def
fail=0
bad() { echo "FAIL: $*"; fail=1; }

out=$(mktemp)
trap 'rm -f "$out"' EXIT
"$epsil" params --markdown > "$out" || bad "epsil params --markdown exited with $?"
if ! diff -u "$doc" "$out" > /dev/null; then
    diff -u "$doc" "$out" | head -40
    bad "docs/parameters.md is stale: run 'build/tools/epsil params --markdown > docs/parameters.md'"
fi

nparams=$(grep -cE '^[DIS]\(' "$def")
nsections=$(grep -cE '^SECTION\(' "$def")
nrows=$(grep -cE '^\| `' "$doc")
nheads=$(grep -cE '^## \[' "$doc")
[ "$nparams" -gt 100 ] || bad "only $nparams parameter lines found in params.def"
[ "$nrows" -eq "$nparams" ] || bad "$nrows table rows in docs/parameters.md, $nparams parameters in params.def"
[ "$nheads" -eq "$nsections" ] || bad "$nheads section headings in docs/parameters.md, $nsections in params.def"

# Every parameter line of params.def, as "section key default lo hi" (S lines: "section key - - -"),
# then every row of the doc as "section key unit default lo hi"; awk compares them numerically.
sed -nE 's/^[DI]\(([a-z_]+), *([A-Za-z0-9_]+), *([-+.eE0-9]+), *([-+.eE0-9]+), *([-+.eE0-9]+),.*/\1 \2 \3 \4 \5/p;
         s/^S\(([a-z_]+), *([A-Za-z0-9_]+),.*/\1 \2 - - -/p' "$def" > "$out.def"
[ "$(wc -l < "$out.def")" -eq "$nparams" ] || bad "could not read every parameter line of params.def"
awk -F' \\| ' -v OFS='\t' '
    /^## \[/ { sec = substr($0, 5); sub(/\].*/, "", sec); next }
    /^\| `/  { key = $1; gsub(/^\| `|`$/, "", key); range = $4; gsub(/[][,]/, " ", range);
               split(range, r, " "); print sec, key, $2, $3, (r[1] == "" ? "-" : r[1]), (r[2] == "" ? "-" : r[2]) }
' "$doc" > "$out.doc"
result=$(awk -F'\t' '
    NR == FNR { split($0, d, " "); want[d[1] " " d[2]] = d[3] " " d[4] " " d[5]; next }
    {
        k = $1 " " $2
        if (!(k in want)) { print "row " k " is not a parameter of that section in params.def"; next }
        split(want[k], w, " ")
        if (w[1] != "-" && ($4 + 0 != w[1] + 0 || $5 + 0 != w[2] + 0 || $6 + 0 != w[3] + 0))
            print k ": default/range " $4 " [" $5 ", " $6 "] against params.def " want[k]
        u = $3
        if ($2 ~ /_per_/) { seen[k] = 1; next }
        if ($2 ~ /_N$/ && u != "N") print k ": unit " u ", expected N"
        if ($2 ~ /_s$/ && u != "s") print k ": unit " u ", expected s"
        if ($2 ~ /_hz$/ && u != "Hz") print k ": unit " u ", expected Hz"
        if ($2 ~ /_N_per_m$/ && u != "N/m") print k ": unit " u ", expected N/m"
        if ($2 ~ /_scale$/ && u != "–") print k ": unit " u ", expected –"
        seen[k] = 1
    }
    END { for (k in want) if (!(k in seen)) print "parameter " k " has no row under its section" }
' "$out.def" "$out.doc")
rm -f "$out.def" "$out.doc"
[ -z "$result" ] || bad "$result"

[ "$fail" -eq 0 ] && echo "docs/parameters.md: $nrows parameters in $nheads sections, current"
exit "$fail"
