#!/usr/bin/env bash
# Set up the environment (first run: ~30 s) and run the whole test suite: core tests, the ROS 2
# nodes over DDS as real processes, the colcon build check, lint. Extra args go to pytest.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=$(bash "$root/scripts/setup_env.sh" | tail -n 1)
# shellcheck source=scripts/dds_env.sh
source "$root/scripts/dds_env.sh"
cd "$root"
echo "test: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE" >&2
"$venv/bin/ruff" check .
exec "$venv/bin/python" -m pytest -p no:cacheprovider "$@"
