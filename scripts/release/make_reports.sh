#!/usr/bin/env bash
# The committed reports: UPF-64 (first 100 tasks of each topology) and UPF-128 (first 50), shipped weights, CPU.
# The named suites are built on first use with the default seed and cached (~/.cache/upathfinder or $UPATHFINDER_CACHE).
set -euo pipefail
cd "$(dirname "$0")/../.."
UP=.venv/bin/upathfinder
$UP report --suite upf64 --out reports/upf64 --per-topology "${PER64:-100}" \
    --batch-sizes 1,5,10,50,100,500 "$@"
$UP report --suite upf128 --out reports/upf128 --per-topology "${PER128:-50}" \
    --planners astar upath coarse transpath wastar:2 wastar:5 wastar:10 oracle \
    --batch-sizes 1,5,10,50,100 --timing-tasks 100 "$@"
