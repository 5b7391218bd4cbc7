#!/bin/bash
# Peak memory of one `gtubes build`: RssAnon and RssFile of the process sampled every 100 ms
# (VmHWM alone cannot tell the build's working memory from the mapped input's pages).
#
#   benchsuite/build_peak.sh GTUBES INPUT OUT.gtscene [build flags...]
#
# Prints the build's summary line, then `peak total / anonymous / file-backed` in GB and when.
# Example (docs/scene-format.md, "Inputs in other formats"):
#   benchsuite/build_peak.sh target/release/gtubes sv50.tubes /tmp/x.gtscene --layout compact --threads 2
set -eu
if [ $# -lt 3 ]; then
  sed -n '2,9p' "$0"; exit 2
fi
g=$1; input=$2; out=$3; shift 3
samples=$(mktemp)
trap 'rm -f "$samples"' EXIT
"$g" build "$input" -o "$out" "$@" 2> >(grep -v '^\s*$' | tail -n 3 >&2) &
pid=$!
t0=$(date +%s%N)
while kill -0 "$pid" 2>/dev/null; do
  if s=$(cat /proc/$pid/status 2>/dev/null); then
    a=$(awk '/^RssAnon/{print $2}' <<<"$s"); f=$(awk '/^RssFile/{print $2}' <<<"$s")
    [ -n "$a" ] && echo "$(( ($(date +%s%N) - t0) / 1000000 )) $a $f" >> "$samples"
  fi
  sleep 0.1
done
wait "$pid"
awk '{ t = $2 + $3; if (t > m) { m = t; at = $1; an = $2; fi = $3 } }
     END { printf "peak %.3f GB (anonymous %.3f, file-backed %.3f) at %.1f s\n",
           m * 1024 / 1e9, an * 1024 / 1e9, fi * 1024 / 1e9, at / 1000 }' "$samples"
