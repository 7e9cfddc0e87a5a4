#!/usr/bin/env bash
# Takes what one run_gpu.sh call brought back into the checkout:
#
#   bash benchmarks/take_gpu_results.sh FILES_AT CARD     # CARD: h100 or h200 (from card.txt)
#
# FILES_AT is the folder the device tool's reply names. run_gpu.sh packs RESULTS.md and the
# call's JSON flat into results.tgz (the device returns few files); RESULTS.md already holds
# the card's rows (written there by the benchmarks) and replaces the checkout's, and each
# JSON goes to benchmarks/results/ with the host tag "-vm" renamed to the card, so the
# files of different cards sit side by side. live.log and card.txt are left where they are.
set -euo pipefail
[[ $# -eq 2 ]] || { echo "usage: $0 FILES_AT CARD" >&2; exit 2; }
src=$1 card=$2
[[ $card =~ ^(h100|h200)$ ]] || { echo "CARD must be h100 or h200, got '$card'" >&2; exit 2; }
root=$(cd "$(dirname "$0")/.." && pwd)
archive=$(find "$src" -name results.tgz | head -1)
[[ -n $archive ]] || { echo "no results.tgz under $src (see live.log there)" >&2; exit 1; }
unpacked=$(mktemp -d)
tar -xzf "$archive" -C "$unpacked"
if [[ -f $unpacked/RESULTS.md ]]; then
  cp "$unpacked/RESULTS.md" "$root/benchmarks/RESULTS.md"
  echo "took RESULTS.md"
fi
for json in "$unpacked"/*.json; do
  [[ -e $json ]] || continue
  name=$(basename "$json")
  cp "$json" "$root/benchmarks/results/${name/-vm/-$card}"
  echo "took $name as ${name/-vm/-$card}"
done
echo "logs of each step: $unpacked"
