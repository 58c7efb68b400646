"""Rewrite the wheel builder's Python paths in the ROS wheels' exported CMake files.

The Jazzy wheels on PyPI export CMake targets whose INTERFACE_INCLUDE_DIRECTORIES name
/opt/python/cp311-cp311/include/python3.11 and that interpreter's numpy include dir. CMake then
refuses every target that links them ("includes non-existent path"). This points both at the
interpreter and numpy of the given virtual environment. Running it twice changes nothing.
"""
import pathlib
import sys
import sysconfig

import numpy

BUILDER = '/opt/python/cp311-cp311'


def main(argv):
    if len(argv) != 2:
        raise SystemExit('usage: fix_cmake_paths.py VENV')
    venv = pathlib.Path(argv[1])
    py_include = sysconfig.get_paths()['include']
    np_include = numpy.get_include()
    builder_np = BUILDER + '/lib/python3.11/site-packages/numpy/_core/include'
    builder_py = BUILDER + '/include/python3.11'
    changed = 0
    for path in sorted((venv / 'share').glob('*/cmake/*.cmake')):
        text = path.read_text()
        if BUILDER not in text:
            continue
        new = text.replace(builder_np, np_include).replace(builder_py, py_include)
        if new != text:
            tmp = path.with_suffix('.cmake.tmp')
            tmp.write_text(new)
            tmp.replace(path)
            changed += 1
    print(f'[setup] CMake path fix: {changed} files now use {py_include} and {np_include}')


if __name__ == '__main__':
    main(sys.argv)
