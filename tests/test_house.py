"""The house rules between the packages, read from the import statements of every Python file
under src/ (modules and their tests alike), so a new import that breaks them fails here:

- landair_model imports none of the other landair packages (it is the shared robot model);
- landair_common imports only landair_msgs of them (plumbing, no model, no node logic);
- landair_sim, landair_fsm and landair_control stand side by side: none imports another, and
  they share only landair_model, landair_common and landair_msgs;
- only landair_bringup (the orchestration) imports them together;
- tf2_msgs (src/tf2_msgs: TFMessage where the environment lacks it) is an interface package
  with no Python of its own.
"""
import ast
import os

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
ALLOWED = {
    'landair_msgs': set(),
    'tf2_msgs': set(),
    'landair_model': set(),
    'landair_common': {'landair_msgs'},
    'landair_sim': {'landair_msgs', 'landair_model', 'landair_common'},
    'landair_fsm': {'landair_msgs', 'landair_model', 'landair_common'},
    'landair_control': {'landair_msgs', 'landair_model', 'landair_common'},
    'landair_bringup': {'landair_msgs', 'landair_model', 'landair_common', 'landair_sim',
                        'landair_fsm', 'landair_control'},
}


def imported_packages(path):
    """The top-level landair_* package names a Python file imports (any import statement,
    also inside functions), and the strings it hands to importlib/pytest.importorskip."""
    with open(path, encoding='utf-8') as f:
        tree = ast.parse(f.read(), path)
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split('.')[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split('.')[0])
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and getattr(node.func, 'attr', getattr(node.func, 'id', '')) in (
                  'importorskip', 'import_module')):
            names.add(node.args[0].value.split('.')[0])
    return {n for n in names if n.startswith('landair_')}


def python_files(package):
    for base, dirs, files in os.walk(os.path.join(ROOT, 'src', package)):
        dirs[:] = [d for d in dirs if d != '__pycache__']
        yield from (os.path.join(base, f) for f in files if f.endswith('.py'))


@pytest.mark.parametrize('package', sorted(ALLOWED))
def test_package_imports_only_what_the_house_allows(package):
    wrong = {}
    for path in python_files(package):
        extra = imported_packages(path) - ALLOWED[package] - {package}
        if extra:
            wrong[os.path.relpath(path, ROOT)] = sorted(extra)
    assert not wrong, f'{package} imports outside its house rules: {wrong}'


def test_every_package_is_covered():
    packages = {d for d in os.listdir(os.path.join(ROOT, 'src'))
                if os.path.isfile(os.path.join(ROOT, 'src', d, 'package.xml'))}
    assert packages == set(ALLOWED)


def test_the_reader_sees_every_kind_of_import(tmp_path):
    path = tmp_path / 'probe.py'
    path.write_text('import landair_a.x\nfrom landair_b import y\n'
                    'def f():\n    from landair_c.z import w\n'
                    'pytest.importorskip("landair_d.q")\nfrom . import local\n')
    assert imported_packages(str(path)) == {'landair_a', 'landair_b', 'landair_c', 'landair_d'}
