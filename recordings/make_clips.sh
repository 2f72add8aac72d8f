#!/usr/bin/env bash
# Regenerate the golden clips of recordings/ (run from the repository's top folder).
# Each clip is the start of a fresh run, so every output in it has its inputs in it too;
# its `.expected.json` holds the outputs each stage must reproduce (tests/replay).
# Regenerate only when an algorithm changes on purpose, and say why in the commit.
set -euo pipefail
tmp=$(mktemp -d)
antnav sim --scenario corridor --lockstep --no-plot --quiet --record "$tmp/corridor.mcap" > /dev/null
antnav clip "$tmp/corridor.mcap" recordings/corridor-lockstep.mcap --until cmd_vel:40
antnav sim --scenario moving --lockstep --no-plot --quiet --record "$tmp/moving.mcap" > /dev/null
antnav clip "$tmp/moving.mcap" recordings/moving-lockstep.mcap --until cmd_vel:40
antnav sim --scenario default --no-plot --quiet --record "$tmp/default.mcap" > /dev/null
antnav clip "$tmp/default.mcap" recordings/default-realtime.mcap --until cmd_vel:30
python3 -m tests.replay.expected recordings/*.mcap
rm -rf "$tmp"
