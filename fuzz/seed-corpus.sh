#!/usr/bin/env bash
# Builds the seed corpora of the fuzz targets in fuzz/corpus/ (not kept in
# the repository):
#
#   corpus/bvh_read/   every real clip of $SPACETIME_MOCAP_DIR (default
#                      ../shared/data/mocap beside the project root), cut to
#                      its hierarchy and first two frames;
#   corpus/edit_spec/  the constraint files in fuzz/seeds/edit_spec/.
set -euo pipefail
cd "$(dirname "$0")"
dir="${SPACETIME_MOCAP_DIR:-../../shared/data/mocap}"
if ! ls "$dir"/*.bvh >/dev/null 2>&1; then
  echo "no .bvh clips in $dir: set SPACETIME_MOCAP_DIR" >&2
  exit 1
fi
mkdir -p corpus/bvh_read corpus/edit_spec
n=0
for f in "$dir"/*.bvh; do
  # The hierarchy, 'Frames: 2' and the first two data lines.
  awk 'BEGIN { data = -1 }
       data >= 0 { if (data < 2) print; data++; next }
       /^[ \t]*Frames:/ { print "Frames: 2"; next }
       { print }
       /^[ \t]*Frame Time:/ { data = 0 }' "$f" >"corpus/bvh_read/$(basename "$f")"
  n=$((n + 1))
done
cp seeds/edit_spec/*.json corpus/edit_spec/
echo "seeded corpus/bvh_read with $n clips and corpus/edit_spec with $(ls seeds/edit_spec | wc -l) files"
