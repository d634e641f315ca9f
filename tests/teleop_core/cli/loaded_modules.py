"""Which heavy libraries a command loads: a fresh interpreter runs it and lists them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

HEAVY = ('cvxpy', 'numba', 'matplotlib', 'scipy', 'tqdm')
"""Libraries that each cost a noticeable part of a second or more to import."""

ROOT = Path(__file__).resolve().parents[3]

# argv: [-c, heavy libraries as JSON, module, command-line arguments...]
_PROBE = """
import importlib, json, sys
heavy, module, argv = set(json.loads(sys.argv[1])), sys.argv[2], sys.argv[3:]
try:
    code = importlib.import_module(module).main(argv)
except SystemExit as exc:
    code = exc.code
loaded = sorted({name.split('.')[0] for name in sys.modules} & heavy)
sys.stderr.write('\\n' + json.dumps({'code': code, 'heavy': loaded}) + '\\n')
"""


def heavy_modules_loaded_by(module: str, argv: list[str]) -> tuple[int, set[str]]:
    """(exit code, heavy libraries imported) of ``module.main(argv)`` in a fresh process."""
    proc = subprocess.run([sys.executable, '-c', _PROBE, json.dumps(HEAVY), module, *argv],
                          cwd=ROOT, capture_output=True, text=True, check=False, timeout=120)
    last = json.loads(proc.stderr.strip().splitlines()[-1])
    return int(last['code']), set(last['heavy'])
