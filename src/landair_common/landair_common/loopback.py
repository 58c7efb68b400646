"""Loopback-only DDS by default, in the nodes themselves (pure: environment only, no rclpy).

Called before rclpy.init by every landair entry point (landair_common.node_main and the tools
with their own main). Unless the user exported ``ROS_AUTOMATIC_DISCOVERY_RANGE``, the process
runs with ``LOCALHOST`` and without ``ROS_STATIC_PEERS`` (peers would reach off the machine), so
a node started the ``ros2 run`` way, without scripts/env.sh, still stays on this machine. With
LOCALHOST (exported or defaulted) and Fast DDS, and no profile file of the user's own, the
process also gets a Fast DDS profile whose transports are UDPv4 restricted to 127.0.0.1 plus
shared memory, so its receiving sockets (discovery and data, the fixed ports of the domain) bind
127.0.0.1 instead of 0.0.0.0.

What no profile can do (rmw_fastrtps_cpp 8.4.3, Fast DDS 2.14.5): with LOCALHOST the rmw itself
appends a shared-memory and a UDPv4 transport (no allowlist, ``maxInitialPeersRange`` 32) to
the transports the profile loaded (rmw_fastrtps_shared_cpp/src/participant.cpp, the LOCALHOST
case), in code, after the XML. Fast DDS opens the send sockets of a UDPv4 transport without an
allowlist on 0.0.0.0 and on each other interface address (UDPTransportInterface::
OpenOutputChannel), so two ephemeral send sockets bind 0.0.0.0 and the host address whatever
the profile says (traced with strace: the 0.0.0.0 one comes from the no-allowlist branch); its
receiving sockets try 0.0.0.0 on the ports the profile's transport already holds on 127.0.0.1
and fail. None is read; nothing leaves loopback (they send only to 127.0.0.1, the 0.0.0.0 one
a copy of every datagram the profile's socket sends, the other nothing). Locator lists,
initial peers, socket buffer sizes, an allowlist by interface name, FASTDDS_BUILTIN_TRANSPORTS
(only read with the builtin transports, which the rmw turns off) change none of it:
tests/test_reliability.py lists the sockets and fails on anything beyond those two.
"""
import hashlib
import os
import tempfile

RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
# Fast DDS 2.14 (Jazzy) reads FASTRTPS_DEFAULT_PROFILES_FILE; FASTDDS_... is the 3.x name.
PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
PROFILE_XML = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- landair: Fast DDS bound to the loopback interface (landair_common.loopback) -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>landair_loopback_udpv4</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>landair_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="landair_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>landair_shm</transport_id>
        <transport_id>landair_loopback_udpv4</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""


def profile_path():
    """The loopback profile file (written once per content into the temp directory)."""
    digest = hashlib.sha256(PROFILE_XML.encode()).hexdigest()[:12]
    path = os.path.join(tempfile.gettempdir(), f'landair-fastdds-loopback-{digest}.xml')
    if not os.path.exists(path):
        tmp = f'{path}.{os.getpid()}.tmp'
        with open(tmp, 'w', encoding='utf-8') as f:
            f.write(PROFILE_XML)
        os.replace(tmp, path)
    return path


def apply_default(environ=None):
    """Set the loopback defaults in ``environ`` (default os.environ); return it."""
    env = os.environ if environ is None else environ
    if not env.get(RANGE):
        env[RANGE] = 'LOCALHOST'
        env.pop('ROS_STATIC_PEERS', None)
    fastdds = env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') in ('', 'rmw_fastrtps_cpp')
    if (env[RANGE] == 'LOCALHOST' and fastdds and not any(env.get(v) for v in PROFILE_VARS)
            and env.get('LANDAIR_LOOPBACK_PROFILE', '1') != '0'):
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile_path()
    return env
