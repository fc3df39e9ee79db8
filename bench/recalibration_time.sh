#!/usr/bin/env bash
# Recalibration time and peak memory (whole `mctrack recalibrate` process: parse + solve + write)
# for the 5-camera paper replica at several numbers of frame sets. Usage: MCTRACK [sizes...]
set -euo pipefail
MCTRACK=${1:?mctrack binary}; shift
SIZES=${*:-300 1200 5000}
WORK=$(mktemp -d /tmp/mct-bench.XXXXXX); trap 'rm -rf "$WORK"' EXIT
echo "| frame sets | detections | wall s | user s | peak RSS MB | final RMS px |"
echo "|---|---|---|---|---|---|"
for n in $SIZES; do
  "$MCTRACK" simulate --preset paper-r0.9 --frames "$n" --corners exact --corner-noise 0.2 \
    --out "$WORK/s$n" >/dev/null 2>&1
  det=$(python3 -c "import json,sys; print(sum(len(v) for l in open(sys.argv[1]).readlines()[1:] for v in json.loads(l)['cameras'].values()))" "$WORK/s$n/detections.jsonl")
  /usr/bin/time -f "%e %U %M" -o "$WORK/t$n" "$MCTRACK" recalibrate "$WORK/s$n/detections.jsonl" \
    --out "$WORK/c$n" >/dev/null 2>&1
  read -r wall user rss < "$WORK/t$n"
  rms=$(python3 -c "import json,sys; print('%.3f' % json.load(open(sys.argv[1]))['final_rms_px'])" "$WORK/c$n/summary.json")
  echo "| $n | $det | $wall | $user | $((rss / 1024)) | $rms |"
done
