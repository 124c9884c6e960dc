#!/usr/bin/env bash
# Run the shipped damage/2D scenes and keep their JSON/CSV/PNG in comparisons/out/impact/scenes/.
#   ./setup.sh -- bash comparisons/impact/run_scenes.sh
set -e
out=comparisons/out/impact/scenes
mkdir -p "$out"
for s in spall_al_ti_660 copper_plates_100_2d copper_plates_100_axisym ti_ti_700_damage_2d; do
  python -m meshless_plugin.impact meshless_plugin/impact/scenes/$s.toml --json "$out/$s.json" \
    --set output.progress=false --set "output.dir=\"$out/$s\""
done
