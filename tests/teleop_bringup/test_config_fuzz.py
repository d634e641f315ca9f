"""A seeded fuzz of the default configuration through the launcher's checks (no DDS).

Each case mutates config/teleop.yaml (a key dropped, a type changed, a value out of range,
garbage bytes, exponent notation) and runs ``teleop-launch`` up to the start of the nodes: it must
either get there (a valid configuration) or refuse with one clean line and exit 1 or 2, never
a traceback.
"""

from __future__ import annotations

import random
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from teleop_bringup import steps
from teleop_bringup.cli import EXIT_CONFIG, EXIT_REFUSED, main
from teleop_core.config import flatten

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config' / 'teleop.yaml'
CASES = 12
"""Cases per kind of mutation (each seeded by its index)."""


class _StartedError(Exception):
    """The launcher got to the start of the nodes: the configuration passed every check."""


def _leaves(doc: dict[str, Any]) -> list[tuple[str, str]]:
    """(section, dotted key) of every value of the file."""
    return [(sec, key) for sec, body in doc.items()
            for key in flatten(body['ros__parameters'])]


def _set(doc: dict[str, Any], section: str, key: str, value: Any, drop: bool = False) -> None:
    node = doc[section]['ros__parameters']
    *path, last = key.split('.')
    for part in path:
        node = node[part]
    if drop:
        del node[last]
    else:
        node[last] = value


def _mutated_doc(rng: random.Random, change: Callable[[random.Random, Any], Any],
                 drop: bool = False) -> str:
    doc = yaml.safe_load(CONFIG.read_text())
    section, key = rng.choice(_leaves(doc))
    node = doc[section]['ros__parameters']
    for part in key.split('.'):
        node = node[part]
    _set(doc, section, key, change(rng, node), drop)
    return yaml.safe_dump(doc)


def _wrong_type(rng: random.Random, value: Any) -> Any:
    return rng.choice(['text', [1, 'a'], {'x': 1}, True, None, [], 3, 2.5])


def _out_of_range(rng: random.Random, value: Any) -> Any:
    if isinstance(value, list):
        return [_out_of_range(rng, v) for v in value] or [1e300]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return rng.choice([0, -1, -1e6, 1e300, value * 1e9, -value])
    return rng.choice(['nonsense', ''])


def _garbage_text(rng: random.Random) -> str:
    text = CONFIG.read_text()
    pos = rng.randrange(len(text))
    junk = ''.join(rng.choice(':{}[]-&*!|>%@`"\'\t\n#,?') for _ in range(rng.randint(1, 12)))
    return text[:pos] + junk + text[pos:]


def _exponents(rng: random.Random) -> str:
    """Every number with a decimal point, written in exponent notation (1e-1, 2.5e+2)."""
    def sub(m: re.Match[str]) -> str:
        x = float(m.group(0))
        return rng.choice([f'{x:e}', f'{x:E}', f'{x:.3e}'])
    return re.sub(r'(?<![\w.])\d+\.\d+(?![\w.])', sub, CONFIG.read_text())


def _cases() -> list[Any]:
    out: list[Any] = []
    for i in range(CASES):
        rng = random.Random(i)
        out += [pytest.param(_mutated_doc(rng, _wrong_type, drop=True), id=f'drop-{i}'),
                pytest.param(_mutated_doc(rng, _wrong_type), id=f'type-{i}'),
                pytest.param(_mutated_doc(rng, _out_of_range), id=f'range-{i}'),
                pytest.param(_garbage_text(rng), id=f'garbage-{i}')]
    out.append(pytest.param(_exponents(random.Random(0)), id='exponents'))
    return out


def _launch_until_start(path: Path, monkeypatch: pytest.MonkeyPatch) -> int | None:
    """Exit code of the launcher on ``path``; None when it got to the start of the nodes."""
    def started(*args: object) -> None:
        raise _StartedError
    monkeypatch.setattr(steps, 'start', started)
    try:
        return main(['--config', str(path)])
    except _StartedError:
        return None


def _assert_clean(code: int | None, err: str) -> None:
    if code is None:
        return
    assert code in (EXIT_CONFIG, EXIT_REFUSED), err
    lines = [line for line in err.splitlines() if line.startswith('teleop-launch:')]
    assert len(lines) == 1, err
    assert 'Traceback' not in err


@pytest.mark.parametrize('text', _cases())
def test_mutated_config_starts_or_is_refused_cleanly(
        text: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / 'teleop.yaml'
    path.write_text(text)
    code = _launch_until_start(path, monkeypatch)
    _assert_clean(code, capsys.readouterr().err)


@pytest.mark.parametrize('seed', range(3))
def test_binary_config_is_refused_cleanly(
        seed: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    rng = random.Random(seed)
    data = bytearray(CONFIG.read_bytes())
    for _ in range(8):
        data.insert(rng.randrange(len(data)), rng.randrange(0x80, 0x100))
    path = tmp_path / 'teleop.yaml'
    path.write_bytes(bytes(data))
    code = _launch_until_start(path, monkeypatch)
    assert code == EXIT_CONFIG
    _assert_clean(code, capsys.readouterr().err)
