"""src/tf2_msgs: tf2_msgs/msg/TFMessage is built only where the environment has no tf2_msgs.

Here (the PyPI wheels, which lack it) the workspace's build is the one imported, marked as the
stand-in, with upstream's definition; with a tf2_msgs in a prefix of the environment (a native
Jazzy install), configuring the package says so and installing it installs nothing, so the
system's package stays the one found."""
import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
SOURCE = os.path.join(ROOT, 'src', 'tf2_msgs')


def test_here_the_workspace_provides_tf2_msgs():
    import tf2_msgs
    from ament_index_python.packages import get_package_share_directory
    from tf2_msgs.msg import TFMessage
    share = get_package_share_directory('tf2_msgs')
    assert os.path.abspath(tf2_msgs.__file__).startswith(os.path.join(ROOT, 'install', ''))
    assert os.path.isfile(os.path.join(share, 'landair_tf2_msgs_compat'))
    with open(os.path.join(share, 'msg', 'TFMessage.msg'), encoding='utf-8') as f:
        assert f.read().strip() == 'geometry_msgs/TransformStamped[] transforms'
    assert TFMessage.get_fields_and_field_types() == {
        'transforms': 'sequence<geometry_msgs/TransformStamped>'}


@pytest.mark.skipif(shutil.which('cmake') is None, reason='needs cmake')
def test_with_a_system_tf2_msgs_nothing_is_built_or_installed(tmp_path):
    system = tmp_path / 'opt_ros_jazzy'
    (system / 'share' / 'tf2_msgs').mkdir(parents=True)
    shutil.copy(os.path.join(SOURCE, 'package.xml'), system / 'share' / 'tf2_msgs')
    build, install = tmp_path / 'build', tmp_path / 'install'
    build.mkdir()
    env = dict(os.environ, AMENT_PREFIX_PATH=f'{system}:{os.environ.get("AMENT_PREFIX_PATH", "")}')
    done = subprocess.run(['cmake', SOURCE, f'-DCMAKE_INSTALL_PREFIX={install}',
                           f'-DPython3_EXECUTABLE={sys.executable}'], cwd=build, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f'the environment has tf2_msgs in {system}; building nothing' in done.stdout
    done = subprocess.run(['cmake', '--install', '.'], cwd=build, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert not install.exists() or not any(install.rglob('*'))
