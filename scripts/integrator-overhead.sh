#!/bin/sh
# Integrator overhead as callgrind instruction counts (bench/overhead.hpp,
# docs/integration.md "Integrator overhead"):
#   overhead = I(trajectory) / (evaluations x I(derivative) + samples x I(sample))
# Usage: scripts/integrator-overhead.sh [BUILD_DIR]   (default build/release)
set -eu
build=${1:-build/release}
exe="$build/bench/storesep_integrator_overhead"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
if ! valgrind --tool=callgrind --callgrind-out-file="$out/cg.%p" "$exe" >"$out/counts" 2>"$out/log"; then
  cat "$out/log" >&2
  exit 1
fi
# One dump a part, named "SOURCE trajectory|derivative|sample" (x kRepeats
# for the single evaluations).
for f in "$out"/cg.*; do
  trigger=$(sed -n 's/^desc: Trigger: Client Request: //p' "$f")
  totals=$(sed -n 's/^totals: //p' "$f")
  [ -n "$trigger" ] && echo "$trigger $totals"
done >"$out/parts"
awk -v counts="$out/counts" '
  BEGIN { while ((getline line < counts) > 0) {
      split(line, w, " "); ev[w[1]] = w[3]; sa[w[1]] = w[5]; np[w[1]] = w[9]; nd[w[1]] = w[11] } }
  NF == 3 { src = $1; part = $2; n = $3
    if (part == "trajectory") tr[src] = n
    else if (part == "derivative") de[src] = n / 1000
    else if (part == "sample") sm[src] = n / 1000
    else if (part == "derivative_mean") dm[src] = n / np[src]
    else if (part == "sample_mean") smm[src] = n / nd[src] }
  END { for (s in tr) {
      den = ev[s] * de[s] + sa[s] * sm[s]
      printf "%-20s trajectory %d Ir, %d evaluations x %.0f Ir + %d samples x %.0f Ir = %.0f Ir, overhead %.3f\n",
             s, tr[s], ev[s], de[s], sa[s], sm[s], den, tr[s] / den
      # Check on the one evaluation state: the costs averaged over the
      # accepted points and data points of the trajectory itself.
      den = ev[s] * dm[s] + sa[s] * smm[s]
      printf "%-20s   same with trajectory-mean costs: %.0f Ir, %.0f Ir -> overhead %.3f\n",
             "", dm[s], smm[s], tr[s] / den } }' "$out/parts"
