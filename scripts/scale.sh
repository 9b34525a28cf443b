#!/usr/bin/env bash
# Scale study: the built-in example walk at 1k, 10k and 100k frames, and
# the same figure grown to a 300-joint rig (fingers, tail, hair; made by
# `spacetime example --joints 300`), through info, convert, retarget and
# terrain, each under /usr/bin/time -v. Prints a markdown table of wall
# time, CPU time and max RSS (and writes it to $1 when given).
#
#   scripts/scale.sh [TABLE.md]
#
# Environment:
#   SPACETIME_BIN     the binary (default: built here with cargo build --release)
#   SCALE_DIR         work folder for the clips (default: a new temp folder, removed after)
#   SCALE_WALK_FRAMES frame counts of the 21-joint walk (default "1000 10000 100000")
#   SCALE_RIG_FRAMES  frame counts of the 300-joint rig (default "1000 10000 100000")
#   SCALE_RIG_JOINTS  joints of the big rig (default 300)
#   SCALE_TIMEOUT     seconds per command before it counts as failed (default 1800)
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
out_md="${1:-}"
walk_frames="${SCALE_WALK_FRAMES:-1000 10000 100000}"
rig_frames="${SCALE_RIG_FRAMES:-1000 10000 100000}"
rig_joints="${SCALE_RIG_JOINTS:-300}"
limit="${SCALE_TIMEOUT:-1800}"

if [[ ! -x /usr/bin/time ]]; then
    echo "scale.sh: needs GNU time at /usr/bin/time (apt-get install time)" >&2
    exit 2
fi
if [[ -n "${SPACETIME_BIN:-}" ]]; then
    bin="$SPACETIME_BIN"
else
    (cd "$root" && cargo build --release -q -p spacetime-cli)
    bin="${CARGO_TARGET_DIR:-$root/target}/release/spacetime"
fi
if [[ -n "${SCALE_DIR:-}" ]]; then
    work="$SCALE_DIR"
    mkdir -p "$work"
else
    work="$(mktemp -d "${TMPDIR:-/tmp}/spacetime-scale.XXXXXX")"
    trap 'rm -rf "$work"' EXIT
fi
results="$work/results.tsv"
: >"$results"

# Runs one command under /usr/bin/time -v; appends a result row:
# rig joints frames command wall_s cpu_s rss_kb status
measure() {
    local rig="$1" joints="$2" frames="$3" label="$4"
    shift 4
    local tv="$work/time.txt" status
    set +e
    /usr/bin/time -v -o "$tv" timeout "$limit" "$bin" "$@" >"$work/stdout.txt" 2>"$work/stderr.txt"
    status=$?
    set -e
    local wall cpu rss
    wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {
        n = split($2, t, ":"); s = 0
        for (i = 1; i <= n; i++) s = s * 60 + t[i]
        print s }' "$tv")
    cpu=$(awk -F': ' '/User time/ {u = $2} /System time/ {s = $2} END {printf "%.2f", u + s}' "$tv")
    rss=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$tv")
    local what="ok"
    if [[ $status -eq 124 ]]; then
        what="timeout (${limit} s)"
    elif [[ $status -ne 0 ]]; then
        what="exit $status: $(grep -m1 '^error' "$work/stderr.txt" || tail -n1 "$work/stderr.txt")"
    fi
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' \
        "$rig" "$joints" "$frames" "$label" "$wall" "$cpu" "$rss" "$what" >>"$results"
    printf '%-5s %4s joints %7s frames  %-9s %8.2f s wall %8.2f s CPU %8.1f MB  %s\n' \
        "$rig" "$joints" "$frames" "$label" "$wall" "$cpu" "$(awk "BEGIN {print $rss / 1024}")" "$what" >&2
}

# Checks an output reads back with the expected frame count.
check() {
    local file="$1" frames="$2"
    local got
    got=$("$bin" info "$file" | awk '/^frames:/ {print $2}')
    if [[ "$got" != "$frames" ]]; then
        echo "scale.sh: $file has '$got' frames, expected $frames" >&2
        exit 1
    fi
}

case_run() {
    local rig="$1" joints="$2" frames="$3"
    local c="$work/${rig}_${frames}.bvh"
    measure "$rig" "$joints" "$frames" example example -o "$c" --force --frames "$frames" --joints "$joints"
    measure "$rig" "$joints" "$frames" info info "$c"
    measure "$rig" "$joints" "$frames" convert convert "$c" "$work/convert.bvh" --force
    check "$work/convert.bvh" "$frames"
    measure "$rig" "$joints" "$frames" retarget retarget "$c" --scale legs=1.2,arms=0.9 -o "$work/retarget.bvh" --force
    check "$work/retarget.bvh" "$frames"
    measure "$rig" "$joints" "$frames" terrain terrain "$c" -o "$work/terrain.bvh" --force
    check "$work/terrain.bvh" "$frames"
    rm -f "$c" "$work/convert.bvh" "$work/retarget.bvh" "$work/terrain.bvh"
}

load_before=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo "?")
for n in $walk_frames; do case_run walk 21 "$n"; done
for n in $rig_frames; do case_run rig "$rig_joints" "$n"; done
load_after=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo "?")

{
    echo "| rig | joints | frames | command | wall (s) | CPU (s) | max RSS (MB) | CPU µs per joint·frame | RSS bytes per joint·frame | CPU × vs 10× fewer frames | status |"
    echo "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---|"
    awk -F'\t' '
    {
        key = $1 SUBSEP $4
        jf = $2 * $3
        growth = "–"
        if ((key, $3 / 10) in cpu && cpu[key, $3 / 10] > 0)
            growth = sprintf("%.1f", $6 / cpu[key, $3 / 10])
        cpu[key, $3] = $6
        printf "| %s | %d | %d | `%s` | %.2f | %.2f | %.1f | %.3f | %.0f | %s | %s |\n", \
            $1, $2, $3, $4, $5, $6, $7 / 1024, 1e6 * $6 / jf, 1024 * $7 / jf, growth, $8
    }' "$results"
    echo
    echo "Machine: $(nproc) cores ($(awk -F': ' '/model name/ {print $2; exit}' /proc/cpuinfo 2>/dev/null || echo unknown)), $(awk '/MemTotal/ {printf "%.0f GiB", $2 / 1048576}' /proc/meminfo 2>/dev/null || echo "?") RAM; load average before $load_before, after $load_after; $("$bin" --version)."
} >"$work/table.md"
cat "$work/table.md"
if [[ -n "$out_md" ]]; then
    cp "$work/table.md" "$out_md"
fi
