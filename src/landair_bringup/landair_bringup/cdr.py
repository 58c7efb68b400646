"""A small XCDR1 (ROS 2 CDR) decoder built from ``ros2msg`` definitions alone. No rclpy, no
landair code: what the metrics reader needs to decode a bag from the schemas stored in it.

``MessageDecoder(definition, type_name)`` compiles a complete message definition (the MCAP
``ros2msg`` schema text: the top-level .msg text, then per dependency a line of 80 ``=``, a line
``MSG: pkg/Name`` and its text) into a plan. ``decode(data)`` returns the message as one flat
tuple of its leaves in definition order:

- a primitive field is one element (bool, int or float, as struct gives them);
- a fixed array ``T[N]`` of primitives or messages is flattened in place (N, or N times the
  message's element count, elements);
- a string is one ``str``; a sequence ``T[]`` / ``T[<=N]`` is one element: a tuple (of values,
  of strings, or of flat tuples of a message type), ``bytes`` for byte / char / uint8.

``field(name)`` gives the slice of a field in that tuple (``'pose.position'``, ``'step'``,
``'header.stamp.sec'``, ``'rotor_position[2]'``...), which is fixed for a type whatever the
message contents (every sequence and string is one element).

The reader of each type is generated Python code (one function, as the encoder's writer is):
runs of consecutive fixed-size primitives are read with one precompiled ``struct.Struct`` each
(one per start alignment and byte order), so a message of fixed size after its header's
frame_id, such as landair_msgs/PlantState, is read with three calls. Alignment follows XCDR1
as Fast DDS writes it for ROS 2: every primitive aligned to its own size (8 at most) counted
from the end of the 4-byte encapsulation header. ``wstring`` is refused (CdrError).
"""
import struct

DELIMITER = '=' * 80
# name: (struct code, size)
PRIMITIVES = {
    'bool': ('?', 1), 'byte': ('B', 1), 'char': ('B', 1), 'uint8': ('B', 1), 'int8': ('b', 1),
    'int16': ('h', 2), 'uint16': ('H', 2), 'int32': ('i', 4), 'uint32': ('I', 4),
    'int64': ('q', 8), 'uint64': ('Q', 8), 'float32': ('f', 4), 'float64': ('d', 8),
}
BYTE_TYPES = ('byte', 'char', 'uint8')


class CdrError(ValueError):
    """A definition this decoder cannot compile, or data that does not match it."""


def split_definitions(definition, type_name):
    """{'pkg/Name': field text} of a complete definition; the top level is ``type_name``."""
    sections = {}
    name = _short(type_name)
    lines = []
    for line in definition.split('\n'):
        if line.strip() == DELIMITER:
            sections[name] = '\n'.join(lines)
            name, lines = None, []
        elif name is None:
            if not line.startswith('MSG:'):
                raise CdrError(f'{type_name}: expected "MSG: pkg/Name" after a delimiter, '
                               f'got {line!r}')
            name = _short(line[4:].strip())
        else:
            lines.append(line)
    if name is None:
        raise CdrError(f'{type_name}: definition ends with a delimiter')
    sections[name] = '\n'.join(lines)
    return sections


def _short(type_name):
    """'pkg/msg/Name' or 'pkg/Name' -> 'pkg/Name'."""
    parts = type_name.split('/')
    if len(parts) == 3:
        return f'{parts[0]}/{parts[2]}'
    return type_name


def _fields(text):
    """[(type, name)] of a .msg text; constants and comments skipped."""
    out = []
    for line in text.split('\n'):
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        parts = line.split(None, 1)
        if len(parts) < 2:
            raise CdrError(f'cannot read field line {line!r}')
        ftype, rest = parts
        rest = rest.strip()
        words = rest.split()
        if '=' in words[0] or (len(words) > 1 and words[1].startswith('=')):
            continue     # constant: NAME=value or NAME = value
        out.append((ftype, rest.split()[0]))
    return out


def _parse_type(ftype):
    """'float64[4]' -> ('float64', 4); 'T[]' / 'T[<=N]' -> ('T', -1); 'string<=N' -> 'string'."""
    count = None
    if ftype.endswith(']'):
        base, _, dim = ftype[:-1].partition('[')
        if dim == '' or dim.startswith('<='):
            count = -1
        else:
            try:
                count = int(dim)
            except ValueError:
                raise CdrError(f'bad array size in field type {ftype!r}') from None
        ftype = base
    if ftype.startswith('string<=') or ftype.startswith('wstring<='):
        ftype = ftype.split('<=', 1)[0]
    return ftype, count


class _Segment:
    """A run of fixed-size primitives [(code, size, count)], read with one Struct per
    (byte order, start offset mod 8)."""

    __slots__ = ('items', '_cache')

    def __init__(self):
        self.items = []
        self._cache = {}

    def compiled(self, endian, pos):
        key = (endian, (pos - 4) & 7)
        s = self._cache.get(key)
        if s is None:
            off = key[1]
            fmt = [endian]
            for code, size, count in self.items:
                pad = -off % size
                if pad:
                    fmt.append(f'{pad}x')
                fmt.append(f'{count}{code}')
                off += pad + size * count
            s = self._cache[key] = struct.Struct(''.join(fmt))
        return s


class _Compiler:
    """What MessageDecoder and MessageEncoder share: the depth guard, the schema's sections
    (split once at the top level, handed down to nested types) and the name lookup in them."""

    def __init__(self, definition, type_name, sections, depth):
        if depth > 50:
            raise CdrError(f'{type_name}: definitions nest deeper than 50 levels')
        self.type_name = _short(type_name)
        self._sections = sections if sections is not None else split_definitions(
            definition, type_name)

    def _section(self, name, within):
        if name == 'Header':
            name = 'std_msgs/Header'
        elif '/' not in name:
            name = within.split('/')[0] + '/' + name
        name = _short(name)
        if name not in self._sections:
            raise CdrError(f'{self.type_name}: no definition of {name} in the schema')
        return name


class MessageDecoder(_Compiler):
    """Compiled decoder of one message type (see the module docstring)."""

    def __init__(self, definition, type_name, _sections=None, _depth=0):
        super().__init__(definition, type_name, _sections, _depth)
        self._depth = _depth
        self._ops = []        # ('seg', _Segment) | ('str',) | ('seq', kind, arg)
        self._names = {}
        self._width = 0
        self._compile(self.type_name, '', _depth)
        del self._sections
        self._read = self._generate()

    # -- compile -----------------------------------------------------------------------------
    def _fixed(self, code, size, count):
        if not self._ops or self._ops[-1][0] != 'seg':
            self._ops.append(('seg', _Segment()))
        items = self._ops[-1][1].items
        if items and items[-1][0] == code:
            items[-1] = (code, size, items[-1][2] + count)
        else:
            items.append((code, size, count))
        self._width += count

    def _compile(self, type_name, prefix, depth):
        if depth > 50:
            raise CdrError(f'{self.type_name}: definitions nest deeper than 50 levels')
        fields = _fields(self._sections[type_name])
        if not fields:       # an empty struct is serialized as one uint8 (rosidl's rule)
            self._fixed('B', 1, 1)
        for ftype, fname in fields:
            base, count = _parse_type(ftype)
            path = prefix + fname
            start = self._width
            if base == 'wstring':
                raise CdrError(f'{self.type_name}: field {path} is a wstring (not supported)')
            if count == -1:
                if base in PRIMITIVES:
                    self._ops.append(('seq', 'prim', base))
                elif base == 'string':
                    self._ops.append(('seq', 'str', None))
                else:
                    sub = MessageDecoder(None, self._section(base, type_name),
                                         _sections=self._sections, _depth=self._depth + 1)
                    self._ops.append(('seq', 'msg', sub))
                self._width += 1
            elif base in PRIMITIVES:
                code, size = PRIMITIVES[base]
                self._fixed(code, size, count or 1)
            elif base == 'string':
                for _ in range(count or 1):
                    self._ops.append(('str',))
                    self._width += 1
            else:
                sub_name = self._section(base, type_name)
                for i in range(count or 1):
                    sub_prefix = f'{path}[{i}].' if count else path + '.'
                    sub_start = self._width
                    self._compile(sub_name, sub_prefix, depth + 1)
                    if count:
                        self._names[f'{path}[{i}]'] = slice(sub_start, self._width)
            self._names[path] = slice(start, self._width)

    # -- use ---------------------------------------------------------------------------------
    @property
    def width(self):
        """Number of elements in a decoded tuple."""
        return self._width

    def field(self, name):
        """slice of field ``name`` in a decoded tuple (CdrError if the type has no such field)."""
        try:
            return self._names[name]
        except KeyError:
            raise CdrError(f'{self.type_name} has no field {name!r}') from None

    def decode(self, data):
        """Flat tuple of one serialized message (with its 4-byte encapsulation header)."""
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CdrError(f'{self.type_name}: not a plain CDR message (encapsulation '
                           f'{bytes(data[:4]).hex() or "missing"})')
        try:
            out, _ = self._read(data, 4, 0 if data[1] == 1 else 1)
        except (struct.error, IndexError, UnicodeDecodeError) as exc:
            raise CdrError(f'{self.type_name}: data does not match the definition '
                           f'({len(data)} bytes: {exc})') from None
        return out

    # -- code generation ---------------------------------------------------------------------
    def _generate(self):
        """Compile the plan into one Python function ``_read(data, pos, e)`` -> (flat tuple,
        end position); e: 0 little endian, 1 big endian (indexes the per-order structs)."""
        env = {'_U32': (struct.Struct('<I'), struct.Struct('>I')), '_ENDIAN': '<>',
               '_unpack_from': struct.unpack_from, '_CdrError': CdrError,
               '_TYPE': self.type_name}
        lines, parts = [], []
        for i, op in enumerate(self._ops):
            kind = op[0]
            v = f'v{i}'
            if kind == 'seg':
                seg = op[1]
                structs = tuple(tuple(seg.compiled(endian, start + 4) for start in range(8))
                                for endian in '<>')
                env[f'_S{i}'] = structs
                lines += [f's = _S{i}[e][(pos - 4) & 7]',
                          f'{v} = s.unpack_from(data, pos)',
                          'pos += s.size']
                parts.append(f'*{v}')
                continue
            if kind == 'str':
                lines += _string_lines(v)
                parts.append(v)
                continue
            _, what, arg = op
            lines += ['pos += -(pos - 4) & 3',
                      'n, = _U32[e].unpack_from(data, pos)',
                      'pos += 4']
            if what == 'prim':
                code, size = PRIMITIVES[arg]
                if size > 1:
                    lines += ['if n:', f'    pos += -(pos - 4) % {size}']
                lines += [f'end = pos + n * {size}',
                          'if end > len(data):',
                          f"    raise _CdrError(f'{{_TYPE}}: sequence of {{n}} {arg} runs past '"
                          "'the end of the data')"]
                if arg in BYTE_TYPES:
                    lines.append(f'{v} = bytes(data[pos:end])')
                else:
                    lines.append(f"{v} = _unpack_from(_ENDIAN[e] + '%d{code}' % n, data, pos)")
                lines.append('pos = end')
            elif what == 'str':
                lines += ['items = []', 'for _ in range(n):']
                lines += ['    ' + line for line in _string_lines('text')]
                lines += ['    items.append(text)', f'{v} = tuple(items)']
            else:
                env[f'_R{i}'] = arg._read
                lines += ['items = []', 'for _ in range(n):',
                          f'    sub, pos = _R{i}(data, pos, e)',
                          '    items.append(sub)', f'{v} = tuple(items)']
            parts.append(v)
        body = '\n'.join('    ' + line for line in lines)
        result = f'({", ".join(parts)},)' if parts else '()'
        code = f'def _read(data, pos, e):\n{body}\n    return {result}, pos\n'
        exec(compile(code, f'<cdr decoder {self.type_name}>', 'exec'), env)  # noqa: S102
        return env['_read']


def _string_lines(target):
    """Generated lines that read one CDR string at ``pos`` into ``target`` and move ``pos``
    past it (a uint32 length counting the terminating NUL, then the bytes)."""
    return ['pos += -(pos - 4) & 3',
            'n, = _U32[e].unpack_from(data, pos)',
            'pos += 4',
            'end = pos + n',
            'if end > len(data):',
            "    raise _CdrError(f'string of {n} bytes runs past the end of the data')",
            f"{target} = str(data[pos:end - 1 if n else end], 'utf-8')",
            'pos = end']


# -- encoding ----------------------------------------------------------------------------------

_PAD = tuple(bytes(n) for n in range(8))
_U32 = struct.Struct('<I')


class MessageEncoder(_Compiler):
    """Compiled little-endian XCDR1 encoder of one message type, from its complete definition
    (the same text MessageDecoder reads): ``encode(msg)`` -> bytes with the 4-byte encapsulation
    header, for any object whose attributes are named as the definition's fields (generated
    ROS 2 message classes; fixed arrays and sequences as lists, tuples, numpy or array.array
    arrays); ``slots=True`` reads every field from its slot ``_<name>`` instead, as the
    generated ROS 2 Python classes store them (no property call per field). The bytes are
    those rclpy's serializer writes for the same message except the alignment padding, which
    is zero here (rclpy's is left uninitialised; no reader looks at
    it), and the end: the message ends with its last field (rclpy's buffer sometimes carries
    trailing bytes beyond it); tests/test_cdr.py checks every recorded type against rclpy.

    Runs of fixed-size primitives are written with one precompiled struct.Struct per start
    offset mod 8; the per-type writer is generated Python code (one function per type), so a
    landair_msgs/PlantState is three struct calls and a string."""

    def __init__(self, definition, type_name, slots=False, _sections=None, _depth=0):
        super().__init__(definition, type_name, _sections, _depth)
        self._attr = '_' if slots else ''
        self._env = {'_PAD': _PAD, '_U32': _U32, 'struct': struct}
        self._lines = []
        self._seg = None          # (Segment items [(code, size, count)], value expressions)
        self._n = 0
        self._emit_type(self.type_name, 'm', _depth)
        self._flush()
        body = '\n'.join('    ' + line for line in self._lines) or '    pass'
        code = f'def _write(m, parts, off):\n{body}\n    return off\n'
        exec(compile(code, f'<cdr encoder {self.type_name}>', 'exec'), self._env)  # noqa: S102
        self._write = self._env['_write']
        del self._sections

    # -- compile -----------------------------------------------------------------------------
    def _name(self, prefix):
        self._n += 1
        return f'_{prefix}{self._n}'

    def _fixed(self, code, size, count, expr):
        if self._seg is None:
            self._seg = ([], [])
        items, exprs = self._seg
        if items and items[-1][0] == code:
            items[-1] = (code, size, items[-1][2] + count)
        else:
            items.append((code, size, count))
        exprs.append(expr)

    def _flush(self):
        """Emit the pending run of fixed-size primitives."""
        if self._seg is None:
            return
        items, exprs = self._seg
        self._seg = None
        structs = []
        for start in range(8):
            off, fmt = start, ['<']
            for code, size, count in items:
                pad = -off % size
                if pad:
                    fmt.append(f'{pad}x')
                fmt.append(f'{count}{code}')
                off += pad + size * count
            structs.append(struct.Struct(''.join(fmt)))
        name = self._name('S')
        self._env[name] = tuple(structs)
        self._lines += [f's = {name}[off & 7]',
                        f'parts.append(s.pack({", ".join(exprs)}))',
                        'off += s.size']

    def _emit_type(self, type_name, expr, depth):
        if depth > 50:
            raise CdrError(f'{self.type_name}: definitions nest deeper than 50 levels')
        fields = _fields(self._sections[type_name])
        if not fields:       # an empty struct is serialized as one uint8 (rosidl's rule)
            self._fixed('B', 1, 1, '0')
        for ftype, fname in fields:
            base, count = _parse_type(ftype)
            path = f'{expr}.{self._attr}{fname}'
            if base == 'wstring':
                raise CdrError(f'{self.type_name}: field {fname} is a wstring (not supported)')
            if count == -1:
                self._flush()
                self._emit_sequence(base, path, type_name, depth)
            elif base in PRIMITIVES:
                code, size = PRIMITIVES[base]
                if base in BYTE_TYPES:
                    # byte/char/uint8 fields may hold bytes objects (rosidl's 'octet')
                    value = (f'*_bytes_of({path}, {count})' if count else
                             f'_byte_of({path})')
                    self._env['_bytes_of'] = _bytes_of
                    self._env['_byte_of'] = _byte_of
                else:
                    value = f'*_list({path})' if count else path
                    self._env['_list'] = _list
                self._fixed(code, size, count or 1, value)
            elif base == 'string':
                for i in range(count or 1):
                    self._flush()
                    self._emit_string(f'{path}[{i}]' if count else path)
            else:
                sub = self._section(base, type_name)
                for i in range(count or 1):
                    self._emit_type(sub, f'{path}[{i}]' if count else path, depth + 1)

    def _emit_string(self, expr):
        self._lines += [f'b = {expr}.encode()',
                        'n = len(b) + 1',
                        'pad = -off & 3',
                        "parts.append(_PAD[pad] + _U32.pack(n) + b + b'\\0')",
                        'off += pad + 4 + n']

    def _emit_sequence(self, base, expr, within, depth):
        v = self._name('v')
        self._lines += [f'{v} = {expr}',
                        'pad = -off & 3',
                        f'parts.append(_PAD[pad] + _U32.pack(len({v})))',
                        'off += pad + 4']
        if base in PRIMITIVES:
            code, size = PRIMITIVES[base]
            if base in BYTE_TYPES:
                self._env['_bytes_of'] = _bytes_of
                self._lines += [f'if len({v}):',
                                f'    b = bytes(_bytes_of({v}, len({v})))',
                                '    parts.append(b)',
                                '    off += len(b)']
            else:
                self._env['_list'] = _list
                self._lines += [f'if len({v}):',
                                f'    pad = -off % {size}',
                                f"    parts.append(_PAD[pad] + struct.pack('<%d{code}' % "
                                f'len({v}), *_list({v})))',
                                f'    off += pad + {size} * len({v})']
        elif base == 'string':
            self._lines += [f'for e in {v}:',
                            '    b = e.encode()',
                            '    n = len(b) + 1',
                            '    pad = -off & 3',
                            "    parts.append(_PAD[pad] + _U32.pack(n) + b + b'\\0')",
                            '    off += pad + 4 + n']
        else:
            sub = MessageEncoder(None, self._section(base, within), bool(self._attr),
                                 _sections=self._sections, _depth=depth + 1)
            name = self._name('W')
            self._env[name] = sub._write
            self._lines += [f'for e in {v}:',
                            f'    off = {name}(e, parts, off)']

    # -- use ---------------------------------------------------------------------------------
    def encode(self, msg):
        """bytes: the 4-byte encapsulation header (little endian) and the message."""
        parts = [b'\x00\x01\x00\x00']
        self._write(msg, parts, 0)
        return b''.join(parts)


def _list(values):
    """The values of a numpy or array.array array as Python numbers (struct packs those
    fastest), other sequences as they are."""
    tolist = getattr(values, 'tolist', None)
    return values if tolist is None else tolist()


def _byte_of(value):
    """An int of a byte field (rosidl keeps 'octet' fields as bytes of length 1)."""
    return value[0] if isinstance(value, (bytes, bytearray)) else value


def _bytes_of(values, n):
    """n ints of a byte array or sequence (bytes, or a list of ints or 1-byte bytes)."""
    if isinstance(values, (bytes, bytearray)):
        return values
    return [_byte_of(x) for x in values]
