# Source me: DDS hygiene for every run. Discovery stays on this host, and each run gets its own
# domain unless the caller chose one (ROS_DOMAIN_ID 0..101 are valid for Fast DDS on Linux).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  export ROS_DOMAIN_ID=$(( 30 + $$ % 70 ))
fi
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
