"""What the benchmark scripts of bench/ share (they import it as a sibling module: each runs as
``python bench/<script>.py``, which puts bench/ first on sys.path)."""
import json


def write_json(path, doc, indent=1):
    """Write doc as JSON to path (UTF-8); nothing when path is None (no ``--json`` given)."""
    if path:
        with open(path, 'w', encoding='utf-8') as f:
            json.dump(doc, f, indent=indent)
