#!/usr/bin/env bash
# Takes what one run_gpu.sh call brought back into the checkout:
#
#   bash benchmarks/take_gpu_results.sh FILES_AT CARD     # CARD: h100 or h200 (from card.txt)
#
# FILES_AT is the folder the device tool's reply names. run_gpu.sh packs the call's JSON flat
# into results.tgz (the device returns few files). Each JSON goes to benchmarks/results/ with
# its last part, the device's host name (_results.write: NAME-DATE-HOST.json), replaced by
# the card, so that the files of different cards sit side by side; then RESULTS.md's summary
# is regenerated from all the JSON (benchmarks/summary.py). The RESULTS.md in the archive is
# not taken: its summary is the same function of the JSON, and the checkout's text is the
# one to keep. live.log and card.txt are left where they are.
set -euo pipefail
[[ $# -eq 2 ]] || { echo "usage: $0 FILES_AT CARD" >&2; exit 2; }
src=$1 card=$2
[[ $card =~ ^(h100|h200)$ ]] || { echo "CARD must be h100 or h200, got '$card'" >&2; exit 2; }
root=$(cd "$(dirname "$0")/.." && pwd)
archive=$(find "$src" -name results.tgz | head -1)
[[ -n $archive ]] || { echo "no results.tgz under $src (see live.log there)" >&2; exit 1; }
unpacked=$(mktemp -d)
tar -xzf "$archive" -C "$unpacked"
for json in "$unpacked"/*.json; do
  [[ -e $json ]] || continue
  name=$(basename "$json")
  taken=$name
  [[ $name =~ ^(.*-[0-9]{4}-[0-9]{2}-[0-9]{2})-.+\.json$ ]] && taken=${BASH_REMATCH[1]}-$card.json
  cp "$json" "$root/benchmarks/results/$taken"
  echo "took $name as $taken"
done
python3 "$root/benchmarks/summary.py"
echo "logs of each step: $unpacked"
