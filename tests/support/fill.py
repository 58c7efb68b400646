"""Fill any ROS message with distinct, non-default values in every field (by introspection)."""
import importlib
import re

_INT = {'int8': 8, 'uint8': 8, 'int16': 16, 'uint16': 16, 'int32': 32, 'uint32': 32,
        'int64': 64, 'uint64': 64, 'byte': 8, 'octet': 8, 'char': 8}


def _scalar(kind, i):
    if kind in ('double', 'float'):
        return 0.5 + 1.25 * i
    if kind == 'boolean':
        return i % 2 == 0
    if kind in _INT:
        return (3 + i) % 100
    if kind in ('string', 'wstring'):
        return f'text-{i}'
    return None


def _msg_class(kind):
    pkg, name = kind.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def fill(msg, seed=0):
    """Set every field of ``msg`` to a value that differs from its default; returns msg."""
    for i, (field, kind) in enumerate(msg.get_fields_and_field_types().items()):
        n = seed + i + 1
        value = _value(kind, n)
        if kind in ('byte', 'octet'):
            value = bytes([value])
        setattr(msg, field, value)
    return msg


def _value(kind, n):
    match = re.fullmatch(r'(sequence<(.+?)(, \d+)?>|(.+?)\[(\d+)\])', kind)
    if match:
        inner = match.group(2) or match.group(4)
        count = int(match.group(5)) if match.group(5) else 2
        values = [_value(inner, n + k) for k in range(count)]
        return values
    scalar = _scalar(re.sub(r'<\d+>$', '', kind), n)
    if scalar is not None:
        return scalar
    return fill(_msg_class(kind)(), n)
