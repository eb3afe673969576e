#!/usr/bin/env bash
# Set up the environment (first run: ~30 s) and run the main job: plant_simulator, controller
# and setpoint as separate ROS 2 processes over DDS, a 0.1 m ZMP step in closed loop. Writes
# results/step_response.png, results/closed_loop.mcap, results/robot.mp4 (or .gif) with
# results/robot_still.png (MuJoCo offscreen rendering, MUJOCO_GL=egl unless set), and prints
# the tracking metrics. Extra args go to the demo (e.g. --engine mujoco for the rigid-body
# plant with the foot free on the floor, --step 0.05 --hold 8 --out /tmp/run, --no-video).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=$(bash "$root/scripts/setup_env.sh" | tail -n 1)
# shellcheck source=scripts/dds_env.sh
source "$root/scripts/dds_env.sh"
cd "$root"
exec "$venv/bin/python" -m zmp_balance.nodes.demo "$@"
