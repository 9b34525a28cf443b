#!/usr/bin/env bash
# Makes the README's pictures (docs/images/*.png) with the built binary:
# the demo's side and perspective renders and its per-level error plot
# (`spacetime demo`), the quality plot of the demo's terrain edit
# (`spacetime quality --plot`) and the Unitree G1 over the human walk it
# came from (`spacetime robot --render`, when the G1's URDF and the clip
# are in ../shared beside the project). editor.png, a screenshot of the
# browser editor, is not made here.
#
#   scripts/images.sh [OUT_DIR]        (default: docs/images)
#
# Environment:
#   SPACETIME_BIN        the binary (default: built here with
#                        cargo build --release -p spacetime-cli)
#   SPACETIME_MOCAP_DIR  the mocap clips (default: ../shared/data/mocap)
#
# cli/tests/images.rs runs it into a temporary folder, so CI checks that it
# still runs; it does not compare pixels with the committed pictures.
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/docs/images}"
if [[ -n "${SPACETIME_BIN:-}" ]]; then
    bin="$SPACETIME_BIN"
else
    (cd "$root" && cargo build --release --quiet -p spacetime-cli)
    bin="$root/target/release/spacetime"
fi
mocap="${SPACETIME_MOCAP_DIR:-$root/../shared/data/mocap}"
urdf="$root/../shared/data/robots/unitree_g1/g1_29dof_rev_1_0.urdf"
clip="$mocap/accad_f1_B09_walk_turn_left90.bvh"

mkdir -p "$out"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# The demo: walk.bvh, retargeted.bvh, terrain.bvh, scene.json and its
# three pictures.
"$bin" demo -o "$work/demo" > "$work/demo.log" 2>&1 || { cat "$work/demo.log" >&2; exit 1; }
cp "$work/demo/demo.png" "$work/demo/demo_perspective.png" "$work/demo/errors.png" "$out/"
made="demo.png demo_perspective.png errors.png"

"$bin" quality "$work/demo/retargeted.bvh" "$work/demo/terrain.bvh" \
    --scene "$work/demo/scene.json" --plot "$out/quality.png" --force > /dev/null
made="$made quality.png"

if [[ -f "$urdf" && -f "$clip" ]]; then
    "$bin" robot "$clip" --urdf "$urdf" -o "$work/b09_g1.csv" \
        --render "$out/robot.png" --force > "$work/robot.log" 2>&1 \
        || { cat "$work/robot.log" >&2; exit 1; }
    made="$made robot.png"
else
    echo "images.sh: robot.png not made: needs $urdf and $clip" >&2
fi
echo "images.sh: $made -> $out"
