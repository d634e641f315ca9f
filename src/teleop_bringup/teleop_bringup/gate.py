"""The LMI gate of a run: certify the configured delays before any node starts.

``teleop_lmi.certify(config, condition='sound')`` decides a sim run, and
``teleop_lmi.certify_driver`` a ``--arm driver`` run (the loop sampled at the driver's rate, with
``driver.latency`` plus what the simulated arm adds); an uncertified run starts only when forced,
and then carries a loud warning, also stored in the bag's ``custom_data``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import teleop_lmi
from teleop_core.config import TeleopConfig, load_sections
from teleop_core.schema import SIDES
from teleop_core.topics import (
    CUSTOM_CERTIFICATE,
    CUSTOM_DDS_PROFILE,
    CUSTOM_WARNING,
    run_metadata,
)

__all__ = ['Gate', 'certify_config', 'driver_command', 'forced_warning', 'run_custom_data']


@dataclass(frozen=True)
class Gate:
    """Verdict of the LMI certificate on the configured delays."""

    certified: bool
    message: str

    @property
    def verdict(self) -> str:
        """The message, led by CERTIFIED or NOT CERTIFIED (once)."""
        lead = 'CERTIFIED' if self.certified else 'NOT CERTIFIED'
        return self.message if self.message.startswith(lead) else f'{lead}: {self.message}'


def certify_config(config: TeleopConfig, arm: str = 'sim', arm_latency: float = 0.0,
                   driver_command: str = 'effort') -> Gate:
    """Certify the configured delays with the sound LMI, for the arm backend ``arm``.

    ``driver`` with the effort command: the sampled loop at ``timing.publish_rate`` with
    ``driver.latency`` + ``arm_latency`` (the command latency the launcher gives the simulated
    arms). With the impedance command the driver runs the feedback law at its own step, which
    the sampled model does not describe: the sim-mode certificate decides, and says so.
    :raises ConfigError: the configuration has no equilibrium to certify (EquilibriumError),
        or ``arm_latency`` is negative or not finite (LmiInputError).
    """
    # teleop_lmi loads the solvers (over a second) at the first use of a name, here: a
    # launcher refusing a bad value or printing --help never pays for them.
    if arm == 'driver' and driver_command == 'effort':
        cert = teleop_lmi.certify_driver(config, latency_s=config.driver_latency + arm_latency)
        return Gate(bool(cert.certified), str(cert.message))
    cert = teleop_lmi.certify(config, condition='sound')
    note = (' (impedance command: the continuous certificate, the sampled model covers the '
            'effort command only)' if arm == 'driver' else '')
    return Gate(bool(cert.certified), str(cert.message) + note)


def driver_command(config_path: str | Path) -> str:
    """'impedance' when a side section of the parameter file selects it, else 'effort'.

    :raises ConfigError: the file cannot be read.
    """
    sections = load_sections(config_path)
    chosen = {str(sections.get(f'/{side}', {}).get('driver_command', 'effort'))
              for side in SIDES}
    return 'impedance' if 'impedance' in chosen else 'effort'


def forced_warning(gate: Gate) -> str:
    """The warning of a run started although its delays are not certified."""
    return ('WARNING: FORCED RUN: the configured delays are NOT certified by the LMI gate '
            f'({gate.message}); stability is not guaranteed')


def run_custom_data(config: TeleopConfig, config_path: str | Path, gate: Gate,
                    profile: Path | None, source: str) -> list[str]:
    """``key=value`` entries the recorder stores in the bag's ``custom_data``.

    The run configuration, the gate's verdict (and the warning of a forced run), the Fast DDS
    profile and which tool started the run; ``teleop-report`` reads them back.
    """
    meta = run_metadata(config, config_path=str(Path(config_path).resolve()),
                        certified=str(gate.certified).lower(), source=source)
    meta[CUSTOM_CERTIFICATE] = gate.message
    meta[CUSTOM_DDS_PROFILE] = str(profile or 'none')
    custom = [f'{key}={value}' for key, value in meta.items()]
    if not gate.certified:
        custom.append(f'{CUSTOM_WARNING}={forced_warning(gate)}')
    return custom
