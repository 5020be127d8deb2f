#!/bin/bash
# Issue 18's targets against tetra3rs, same frames, same run (docs/performance.md, "Issue 18
# targets against tetra3rs, same run"). Not part of CI or the tests: it needs Python, numpy and
# the peer solvers of the bench folder (../shared/bench, its README.md).
#
#   scripts/peers.sh BENCH_DIR OUT_DIR
#
# BENCH_DIR holds make_frames.py, peer_solve.py and eval_project.py; its venv is under
# $PEERS_DIR (made by BENCH_DIR/setup_env.sh). For each scenario: 1,000 frames from the bench's
# independent generator, then our `boresight identify` and tetra3rs one after the other on
# them, then scripts/peers_score.py writes OUT_DIR/report.md (the tables and every miss).
# Files already in OUT_DIR (frames, databases) are reused; delete OUT_DIR to start over.
# Environment: PEERS_DIR (setup_env.sh's default ~/.cache/boresight-bench), N (frames per scenario, default 1000),
# BORESIGHT (the binary; default: built here with cargo build --release), SEED_OFFSET (added to
# every scenario's seed, default 0: fresh frames of the same scenarios).
set -euo pipefail
BENCH="$(cd "${1:?usage: peers.sh BENCH_DIR OUT_DIR}" && pwd)"
OUT="${2:?usage: peers.sh BENCH_DIR OUT_DIR}"
export PEERS_DIR="${PEERS_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/boresight-bench}"
PY="$PEERS_DIR/venv/bin/python"
N="${N:-1000}"
HERE="$(cd "$(dirname "$0")" && pwd)"
if [ -z "${BORESIGHT:-}" ]; then
    (cd "$HERE/.." && nice -n 10 cargo build --release -q -p boresight)
    BORESIGHT="${CARGO_TARGET_DIR:-$HERE/../target}/release/boresight"
fi
mkdir -p "$OUT"

# name, field of view (deg), centroid noise (px), false detections (Poisson mean), seed.
# 1024 x 1024 px, V 6.5, Johnson V from d3-celestial (band vd3) everywhere.
SCENARIOS="fov10 10 0.1 0 18010
fov20 20 0.1 0 18020
fov30 30 0.1 0 18030
noise05 5 0.5 0 18050
false2 5 0.1 2 18002
base5 5 0.1 0 18005"

{ date -u; uptime; nproc; "$PY" -c 'import tetra3rs; print("tetra3rs", tetra3rs.__version__)'; } \
    > "$OUT/machine.txt"
while read -r name fov noise false seed; do
    seed=$((seed + ${SEED_OFFSET:-0}))
    frames="$OUT/$name.frames.json"
    [ -f "$frames" ] || "$PY" "$BENCH/make_frames.py" --n "$N" --fov "$fov" --width 1024 \
        --height 1024 --mag 6.5 --noise "$noise" --false-stars "$false" --seed "$seed" \
        --band vd3 --out "$frames"
    db="$OUT/tetra3rs_fov$fov.bin"
    [ -f "$db" ] || "$PY" "$BENCH/peer_solve.py" build --solver tetra3rs --fov "$fov" --mag 6.5 \
        --band vd3 --out "$db" --log "$OUT/tetra3rs_builds.jsonl"
    echo "$name: start $(date -u +%T), load $(cut -d' ' -f1-3 /proc/loadavg)" >> "$OUT/machine.txt"
    "$BORESIGHT" identify --frames "$frames" --out "$OUT/$name.ours.jsonl" --force \
        2> "$OUT/$name.ours.log"
    "$PY" "$BENCH/peer_solve.py" solve --solver tetra3rs --frames "$frames" --db "$db" \
        --band vd3 --out "$OUT/$name.tetra3rs.jsonl" 2> "$OUT/$name.tetra3rs.log"
    echo "$name: end $(date -u +%T), load $(cut -d' ' -f1-3 /proc/loadavg)" >> "$OUT/machine.txt"
done <<< "$SCENARIOS"
"$PY" "$HERE/peers_score.py" "$BENCH" "$OUT" $(cut -d' ' -f1 <<< "$SCENARIOS") > "$OUT/report.md"
echo "wrote $OUT/report.md"
