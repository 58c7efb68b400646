"""Complete ROS 2 message definitions (``ros2msg`` encoding) assembled from installed .msg files.

An MCAP file of the ``ros2`` profile carries, per schema, the "complete message definition":
the top-level .msg text first, then for every type it uses, recursively, a delimiter line of 80
``=`` characters, a line ``MSG: pkg/Name`` and that type's .msg text. A reader without our
packages installed decodes every message from this text alone. The layout follows rosbag2's
``LocalMessageDefinitionSource`` (rosbag2_cpp/message_definitions): the file text verbatim,
dependencies in sorted order, depth first, each type once, names as written in the field
(``pkg/Name``; a package-relative ``Name`` becomes ``pkg/Name`` of the including package).

rosidl_runtime_py is not available here, so the .msg files are read from each package's share
directory (``<share>/<pkg>/msg/<Name>.msg``), found with ament_index_python. Action sub-types
(``pkg/action/Name_Goal``, ``_Result``, ``_Feedback``, ``_FeedbackMessage``) are cut from
``<share>/<pkg>/action/<Name>.action``, which rosbag2 does not do (it leaves them empty).

Type hashes (``RIHS01_...``) come from the ``.json`` type descriptions rosidl installs next to
the .msg files. This module does not import rclpy.
"""
import importlib
import json
import os
import re

DELIMITER = '=' * 80 + '\n'
MAX_DEPTH = 50

PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring'))

_NAME = r'[A-Za-z][A-Za-z0-9_]*'
_TYPE_RE = re.compile(rf'^({_NAME})/(?:({_NAME})/)?({_NAME})$')
# First token of a field line, without array suffix ("[4]", "[]", "[<=3]") or string bound.
_FIELD_TYPE_RE = re.compile(r'^([A-Za-z0-9_/]+)(?:<=\d+)?(?:\[[^\]]*\])?$')
_ACTION_PARTS = {'Goal': 0, 'Result': 1, 'Feedback': 2}


class DefinitionError(LookupError):
    """A message definition could not be assembled (unknown type, unreadable or bad file)."""


class TypeNameError(ValueError):
    """A type name is not of the form ``pkg/Name`` or ``pkg/msg/Name`` (or ``pkg/action/...``)."""


def split_type_name(type_name):
    """Split ``pkg/Name`` or ``pkg/<ns>/Name`` into ``(pkg, ns, Name)``; ``ns`` defaults to msg."""
    match = _TYPE_RE.match(type_name) if isinstance(type_name, str) else None
    if match is None:
        raise TypeNameError(
            f'type_name {type_name!r} is not a ROS type name: expected "pkg/Name" or '
            '"pkg/msg/Name" (letters, digits, underscores; starting with a letter)')
    package, namespace, name = match.groups()
    return package, namespace or 'msg', name


def normalize_type_name(type_name):
    """Return the three-part name ``pkg/ns/Name`` used by rclpy and as MCAP schema name."""
    return '/'.join(split_type_name(type_name))


def parse_dependencies(text, package, namespace='msg'):
    """Return the sorted non-primitive field types of a .msg text as ``pkg/Name`` strings.

    text: .msg file content; package, namespace: where the text belongs. A relative name
    resolves to ``pkg/Name`` in a message and to ``pkg/<ns>/Name`` in an action part (as
    rosbags and rosidl's action structure do). Constants (``uint8 X=1``) add nothing.
    """
    deps = set()
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        match = _FIELD_TYPE_RE.match(line.split()[0])
        if match is None:
            raise DefinitionError(f'cannot parse field line {line!r} of a {package} definition')
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        if '/' in field_type:
            deps.add(field_type)
        elif namespace == 'msg':
            deps.add(f'{package}/{field_type}')
        else:
            deps.add(f'{package}/{namespace}/{field_type}')
    return sorted(deps)


def _action_sections(text):
    """Split an .action text into its goal, result and feedback parts (texts, lines kept)."""
    sections = [[]]
    for line in text.splitlines(keepends=True):
        if re.match(r'^---\s*$', line):
            sections.append([])
        else:
            sections[-1].append(line)
    if len(sections) != 3:
        raise DefinitionError(
            f'an .action file must have 3 sections separated by "---", found {len(sections)}')
    return [''.join(s) for s in sections]


def _default_locate(package):
    from ament_index_python.packages import (PackageNotFoundError,
                                             get_package_share_directory)
    try:
        return get_package_share_directory(package)
    except PackageNotFoundError:
        return None


class DefinitionSource:
    """Loads and caches .msg texts and assembles complete definitions.

    locate: callable ``package -> share directory or None``; default: the ament index.
    """

    def __init__(self, locate=None):
        self._locate = locate or _default_locate
        self._texts = {}

    def _share(self, package, type_name):
        share = self._locate(package)
        if not share:
            raise DefinitionError(
                f'no definition for {type_name}: package {package!r} is not in the ament index '
                '(AMENT_PREFIX_PATH)')
        return share

    def _read(self, path, type_name):
        try:
            with open(path, encoding='utf-8') as f:
                return f.read()
        except OSError as exc:
            raise DefinitionError(f'no definition for {type_name}: cannot read {path}: '
                                  f'{exc.strerror}') from None

    def text(self, type_name):
        """Return the .msg text of one type (no dependencies)."""
        package, namespace, name = split_type_name(type_name)
        key = (package, namespace, name)
        if key in self._texts:
            return self._texts[key]
        share = self._share(package, type_name)
        msg_path = os.path.join(share, namespace, name + '.msg')
        plain_msg = os.path.join(share, 'msg', name + '.msg')
        if namespace == 'action' and not os.path.exists(msg_path) and os.path.exists(plain_msg):
            text = self._read(plain_msg, type_name)   # a message used by an action by its name
        elif namespace == 'action' or (namespace == 'msg' and not os.path.exists(msg_path)):
            text = self._action_text(package, name, share, type_name)
        else:
            text = self._read(msg_path, type_name)
        self._texts[key] = text
        return text

    def _action_text(self, package, name, share, type_name):
        base, sep, part = name.rpartition('_')
        if not sep or (part not in _ACTION_PARTS and part != 'FeedbackMessage'):
            raise DefinitionError(
                f'no definition for {type_name}: no {name}.msg in {share} and the name is not an '
                'action part (Name_Goal, Name_Result, Name_Feedback, Name_FeedbackMessage)')
        if part == 'FeedbackMessage':
            # The message published on <action>/_action/feedback (rosidl's action structure).
            return f'unique_identifier_msgs/UUID goal_id\n{base}_Feedback feedback\n'
        action_path = os.path.join(share, 'action', base + '.action')
        return _action_sections(self._read(action_path, type_name))[_ACTION_PARTS[part]]

    def full_text(self, type_name):
        """Return the complete ``ros2msg`` definition of ``type_name`` (rosbag2's layout)."""
        seen = set()

        def append(name, depth):
            if depth <= 0:
                raise DefinitionError(
                    f'definition of {type_name} nests deeper than {MAX_DEPTH} levels')
            text = self.text(name)
            out = [text]
            pkg, namespace, _ = split_type_name(name)
            for dep in parse_dependencies(text, pkg, namespace):
                if dep in seen:
                    continue
                seen.add(dep)
                out.append('\n' + DELIMITER + f'MSG: {dep}\n')
                out.append(append(dep, depth - 1))
            return ''.join(out)

        return append(type_name, MAX_DEPTH)

    def type_hash(self, type_name):
        """Return the RIHS01 type hash from the installed .json description, or '' if unknown."""
        package, namespace, name = split_type_name(type_name)
        full = f'{package}/{namespace}/{name}'
        share = self._locate(package)
        if not share:
            return ''
        candidates = [os.path.join(share, namespace, name + '.json')]
        if namespace == 'action':
            candidates.append(os.path.join(share, 'action', name.rpartition('_')[0] + '.json'))
        for path in candidates:
            try:
                with open(path, encoding='utf-8') as f:
                    hashes = json.load(f).get('type_hashes', [])
            except (OSError, ValueError):
                continue
            for entry in hashes:
                if entry.get('type_name') == full:
                    return entry.get('hash_string', '')
        return ''


def import_type(type_name):
    """The Python class of a ROS message type (``pkg/msg/Name``; action parts as in
    ``pkg/action/Name_Feedback`` or ``pkg/action/Name_FeedbackMessage``).

    Raises DefinitionError naming the type when its package or class is not importable.
    """
    package, namespace, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f'{package}.{namespace}')
        if hasattr(module, name):
            return getattr(module, name)
        base, _, part = name.rpartition('_')
        action = getattr(module, base)
        holder = action if hasattr(action, part) else action.Impl
        return getattr(holder, part)
    except (ImportError, AttributeError) as exc:
        raise DefinitionError(f'message type {type_name} is not importable: {exc}') from None


def full_definition(type_name, locate=None):
    """Complete ``ros2msg`` definition text of ``type_name`` (see DefinitionSource.full_text)."""
    return DefinitionSource(locate).full_text(type_name)


def split_full_definition(text):
    """Split a complete definition into ``[(type_name or None for the top level, text), ...]``."""
    parts = text.split('\n' + DELIMITER)
    out = [(None, parts[0])]
    for part in parts[1:]:
        header, _, body = part.partition('\n')
        if not header.startswith('MSG: '):
            raise DefinitionError(f'definition section starts with {header!r}, not "MSG: "')
        out.append((header[5:].strip(), body))
    return out
