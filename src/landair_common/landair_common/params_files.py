"""Parameter files checked before rclpy.init (pure: YAML only, no rclpy).

rcl reads ``--params-file`` itself: a missing or non-YAML file then fails inside rclpy.init
with an RCLError traceback, and a file whose node keys match no node, or only another node,
is silently ignored (its parameters never reach anyone). ``check_params_files`` refuses each
of these with one line (ParamsFileError, exit status 2 in landair_common.node_main):

- the file is missing, unreadable, not UTF-8 text or not YAML, or not a mapping of node keys;
- a node key (``plant``, ``/plant``, ``/ns/plant``) names no node of the stack
  (``STACK_NODES``; a typo such as ``planer``); keys with wildcards (``/**``) match any node;
- no key of the file matches this node: another node's file (``fsm`` given the planner's), or
  a key for another namespace (``fsm`` is /fsm: a node started with ``-r __ns:=/r2`` is /r2/fsm
  and needs ``/r2/fsm`` or ``/**/fsm``; rcl would ignore the file);
- a ``-p`` without ``NAME:=VALUE``.
"""
import re
import sys

import yaml

STACK_NODES = ('plant', 'fsm', 'planner', 'controller', 'viz', 'record', 'replay')


class ParamsFileError(ValueError):
    """A --params-file that rcl would refuse with a traceback, or that would be ignored."""


def params_file_args(args):
    """Paths given with ``--params-file`` inside the ``--ros-args`` sections of ``args``. A
    ``-p``/``--param`` without ``name:=value`` raises ParamsFileError (rcl would log its own
    error line and a lexer trace first)."""
    paths, in_ros, it = [], False, iter(args)
    for tok in it:
        if tok == '--ros-args':
            in_ros = True
        elif tok == '--':
            in_ros = False
        elif in_ros and tok == '--params-file':
            paths.append(next(it, None))
        elif in_ros and tok in ('-p', '--param'):
            rule = next(it, None)
            name, sep, _ = (rule or '').partition(':=')
            if not sep or not name:
                raise ParamsFileError(f"'{tok} {rule or ''}'".replace(" '", "'") +
                                      ' must be -p NAME:=VALUE')
    return paths


def node_namespace(args, node_name):
    """The namespace ``-r __ns:=NS`` (or ``-r <node_name>:__ns:=NS``) of ``args`` gives the node,
    '/' without one (the last rule wins, as in rcl)."""
    namespace, in_ros, it = '/', False, iter(args)
    for tok in it:
        if tok == '--ros-args':
            in_ros = True
        elif tok == '--':
            in_ros = False
        elif in_ros and tok in ('-r', '--remap'):
            rule = next(it, None) or ''
            lhs, sep, rhs = rule.partition(':=')
            if sep and lhs in ('__ns', f'{node_name}:__ns'):
                namespace = rhs if rhs.startswith('/') else '/' + rhs
    return namespace


def _key_regex(key):
    """rcl's node-key rule as a regex over fully qualified names: a key without a leading '/'
    is absolute ('fsm' is /fsm); '*' is one name token, '**' any number of them."""
    parts = []
    for token in str(key).strip('/').split('/'):
        if token == '**':
            parts.append('(/[^/]+)*')
        else:
            parts.append('/' + ''.join('[^/]*' if c == '*' else '[^/]' if c == '?'
                                       else re.escape(c) for c in token))
    return re.compile(''.join(parts) + r'\Z')


def _key_matches(key, fqn):
    return _key_regex(key).match(fqn) is not None


def check_params_file(path, node_name, known=STACK_NODES, namespace='/'):
    """Raise ParamsFileError for a file the node ``namespace``/``node_name`` must not start with
    (module docstring)."""
    if path is None:
        raise ParamsFileError('--params-file needs a path')
    try:
        with open(path, 'rb') as f:
            text = f.read().decode('utf-8')
    except OSError as exc:
        raise ParamsFileError(f"params file '{path}': {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise ParamsFileError(f"params file '{path}' is not UTF-8 text (byte {exc.start})") \
            from exc
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = getattr(exc, 'problem_mark', None)
        at = f' at line {where.line + 1}' if where is not None else ''
        raise ParamsFileError(f"params file '{path}' is not YAML{at}") from exc
    if not isinstance(doc, dict) or not doc:
        raise ParamsFileError(f"params file '{path}' must map node names to "
                              "'ros__parameters:' (e.g. 'plant: ros__parameters: ...')")
    for key, value in doc.items():
        wild = '*' in str(key) or '?' in str(key)
        if not wild and str(key).rstrip('/').rsplit('/', 1)[-1] not in known:
            raise ParamsFileError(f"params file '{path}': node key '{key}' names no node of the "
                                  f"stack ({', '.join(known)})")
        if not isinstance(value, dict) or 'ros__parameters' not in value:
            raise ParamsFileError(f"params file '{path}': node key '{key}' needs "
                                  "'ros__parameters:'")
    fqn = namespace.rstrip('/') + '/' + node_name
    if not any(_key_matches(k, fqn) for k in doc):
        same = [str(k) for k in doc if str(k).rstrip('/').rsplit('/', 1)[-1] == node_name]
        hint = (f"; node key '{same[0]}' is for another namespace: this node is {fqn} (key "
                f"'{fqn}' or '/**/{node_name}')") if same else ''
        who = node_name if namespace == '/' else fqn
        raise ParamsFileError(f"params file '{path}' has no parameters for node '{who}' "
                              f"(its node keys: {', '.join(map(str, doc))}){hint}")


def check_params_files(args, node_name, known=STACK_NODES):
    """check_params_file for every --params-file of ``args`` (default sys.argv), for the node
    in the namespace the arguments give it (``node_namespace``)."""
    args = sys.argv if args is None else args
    namespace = node_namespace(args, node_name)
    for path in params_file_args(args):
        check_params_file(path, node_name, known, namespace)
