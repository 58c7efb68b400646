# Source this file to use the landair workspace:  source scripts/env.sh
# It activates .venv, points ament/CMake at the ROS wheels inside it, sources the built workspace
# and makes DDS loopback-only. To run on a real robot network instead, export
# LANDAIR_DISCOVERY_RANGE=SUBNET (and your ROS_DOMAIN_ID) before sourcing.
_landair_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -x "$_landair_root/.venv/bin/python" ]; then
    echo "landair: .venv missing; run 'make setup' first" >&2
    return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
VIRTUAL_ENV_DISABLE_PROMPT=1 source "$_landair_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$_landair_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$_landair_root/.venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${LANDAIR_DISCOVERY_RANGE:-LOCALHOST}"
# Static peers reach other machines whatever the range: loopback-only means none.
if [ "$ROS_AUTOMATIC_DISCOVERY_RANGE" = LOCALHOST ]; then unset ROS_STATIC_PEERS; fi
# 101: outside the 10..100 range that DomainLease hands to tests and runs, so a hand-started
# node never lands in a test's domain.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-101}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# The ROS wheels re-exec every Python process once to set LD_LIBRARY_PATH; set it here instead.
_landair_libs="$_landair_root/.venv/lib"
for _d in "$_landair_root"/.venv/lib/python3*/site-packages/ros_*.libs; do
    [ -d "$_d" ] && _landair_libs="$_landair_libs:$_d"
done
export LD_LIBRARY_PATH="$_landair_libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
unset _landair_libs _d
if [ "${1:-}" != "--no-workspace" ] && [ -f "$_landair_root/install/local_setup.bash" ]; then
    # local_setup.bash reads unset variables; relax nounset while sourcing it.
    case $- in *u*) _landair_u=1; set +u ;; *) _landair_u=0 ;; esac
    # shellcheck disable=SC1091
    source "$_landair_root/install/local_setup.bash"
    [ "$_landair_u" = 1 ] && set -u
    unset _landair_u
fi
unset _landair_root
