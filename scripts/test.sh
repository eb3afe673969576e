#!/usr/bin/env bash
# Set up the environment (first run: ~30 s) and run the whole test suite: core tests, the ROS 2
# nodes over DDS as real processes, the network-namespace tests, the colcon build check, lint.
# Extra args go to pytest. This is the README's test command and what CI (.ci/run) runs.
#
# The network-namespace tests (test/reliability/test_reliability_netns.py) need root, `ip`
# (iproute2) and `iptables`. Run as root with apt-get, this installs the missing ones (one
# quiet `apt-get update`, then `apt-get install`); otherwise, or with ZMP_INSTALL_SYSTEM_TOOLS=0,
# it installs nothing and those tests are skipped with a reason naming the missing tool (under
# CI=true such a skip is a failure).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

missing=""
command -v ip >/dev/null 2>&1 || missing="$missing iproute2"
command -v iptables >/dev/null 2>&1 || missing="$missing iptables"
if [ -n "$missing" ]; then
  if [ "${ZMP_INSTALL_SYSTEM_TOOLS:-1}" != 0 ] && [ "$(id -u)" = 0 ] \
     && command -v apt-get >/dev/null 2>&1; then
    echo "test: installing$missing with apt-get (for the network-namespace tests)" >&2
    log=$(mktemp)
    # shellcheck disable=SC2086  # $missing is a list of package names
    if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
             --no-install-recommends $missing; } >"$log" 2>&1; then
      tail -n 5 "$log" >&2
      echo "test: could not install$missing: the tests that need them will be skipped" >&2
    fi
    rm -f "$log"
  else
    echo "test:$missing not installed, and not installing (that needs root, apt-get and" \
         "ZMP_INSTALL_SYSTEM_TOOLS unset or 1): the tests that need them will be skipped" >&2
  fi
fi

venv=$(bash "$root/scripts/setup_env.sh" | tail -n 1)
# shellcheck source=scripts/dds_env.sh
source "$root/scripts/dds_env.sh"
cd "$root"
echo "test: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE" >&2
"$venv/bin/ruff" check .
exec "$venv/bin/python" -m pytest -p no:cacheprovider "$@"
