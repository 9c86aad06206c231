#!/usr/bin/env bash
# The main job: set everything up, then a complete cartpole learning session with the synthetic teacher
# (HSBC, gamma 0.2, 20 % false labels, 51 rounds + final evaluation). Extra key=value arguments override
# config/session.yaml, e.g. scripts/run_session.sh seed=3 teacher=flips:3 gamma=0.3
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
cd "$ROOT"
exec "$ROOT/.catkin_ws/devel/lib/hsbc_alignment/hsbc_session" --config "$ROOT/config/session.yaml" "$@"
