"""With test files of two folders (two conftests, a domain lease each) interleaved on the command
line, os.environ (read by rclpy.init in the process) and ``ros_domain.env()`` (given to
children) name the same domain in every test: the folder's own."""
import sys
import textwrap

from landair_common.process import run as run_child

CONFTEST = 'from landair_common.testing import session_domain_fixture\n' \
           'ros_domain, ros_domain_applied = session_domain_fixture()\n'
CHECK = textwrap.dedent('''
    import os

    def test_environment_names_the_leased_domain(ros_domain):
        assert os.environ['ROS_DOMAIN_ID'] == str(ros_domain.domain_id)
        assert ros_domain.env()['ROS_DOMAIN_ID'] == os.environ['ROS_DOMAIN_ID']
        with open(os.environ['DOMAIN_LOG'], 'a') as f:
            f.write(os.path.basename(os.path.dirname(__file__)) + ' '
                    + os.environ['ROS_DOMAIN_ID'] + '\\n')
''')


def test_two_conftests_interleaved_each_test_in_its_folders_domain(tmp_path, ros_domain):
    for folder, names in (('a', ('test_a1.py', 'test_a2.py')), ('b', ('test_b.py',))):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / 'conftest.py').write_text(CONFTEST)
        for name in names:
            (tmp_path / folder / name).write_text(CHECK)
    log = tmp_path / 'domains.txt'
    env = ros_domain.env()
    env['DOMAIN_LOG'] = str(log)
    done = run_child([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                      '--import-mode=importlib', '--rootdir', str(tmp_path),
                      'a/test_a1.py', 'b/test_b.py', 'a/test_a2.py'],
                     env=env, cwd=str(tmp_path), capture_output=True, text=True,
                     timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    seen = [line.split() for line in log.read_text().splitlines()]
    assert [folder for folder, _ in seen] == ['a', 'b', 'a'], seen
    assert seen[0][1] == seen[2][1] != seen[1][1], seen      # a folder keeps its own domain
