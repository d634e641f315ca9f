"""The DDS environment of the nodes for each transport and profile choice (no DDS)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from teleop_bringup.dds_env import (
    DOMAIN_ENV,
    RANGE_ENV,
    TRANSPORT_ENV,
    TRANSPORTS,
    TransportError,
    dds_environment,
    launcher_environment,
)
from teleop_bringup.dds_profile import PROFILE_ENV

PROFILE = Path('/cfg/fastdds.xml')


def test_default_transport_keeps_rmw_fastrtps_choice_on_localhost() -> None:
    dds = dds_environment('default', PROFILE, {})
    assert dds.values == {RANGE_ENV: 'LOCALHOST', PROFILE_ENV: str(PROFILE)}
    assert not dds.notes
    # A range the caller chose is kept.
    assert dds_environment('default', PROFILE, {RANGE_ENV: 'SUBNET'}).values[RANGE_ENV] == \
        'SUBNET'


@pytest.mark.parametrize('transport', [t for t in TRANSPORTS if t != 'default'])
def test_a_chosen_transport_widens_the_range_to_subnet(transport: str) -> None:
    dds = dds_environment(transport, None, {})
    assert dds.values[TRANSPORT_ENV] == transport
    assert dds.values[RANGE_ENV] == 'SUBNET'
    assert not dds.notes  # unset means SUBNET already: nothing changed
    # Under LOCALHOST rmw_fastrtps would replace the transport: say so, and use SUBNET.
    dds = dds_environment(transport, None, {RANGE_ENV: 'LOCALHOST'})
    assert dds.values[RANGE_ENV] == 'SUBNET'
    assert dds.notes == [f'--transport {transport} needs {RANGE_ENV}=SUBNET (was LOCALHOST); '
                         'using SUBNET']


def test_unknown_transport_is_refused() -> None:
    with pytest.raises(TransportError, match="'DEFAULT'"):
        dds_environment('DEFAULT', None, {})


def test_no_profile_removes_the_callers_one() -> None:
    with_profile = dds_environment('default', PROFILE, {PROFILE_ENV: '/other.xml'})
    assert with_profile.values[PROFILE_ENV] == str(PROFILE)
    assert PROFILE_ENV not in with_profile.unset
    none = dds_environment('default', None, {PROFILE_ENV: '/other.xml'})
    assert PROFILE_ENV not in none.values
    env = launcher_environment({PROFILE_ENV: '/other.xml', 'HOME': '/h'}, 5, none)
    assert PROFILE_ENV not in env
    assert env['HOME'] == '/h'


def test_launcher_environment_isolates_the_domain_and_puts_the_packages_first() -> None:
    dds = dds_environment('UDPv4', PROFILE, {})
    env = launcher_environment({'PYTHONPATH': '/site', DOMAIN_ENV: '0'}, 23, dds,
                               [Path('/src/a'), Path('/src/b')])
    assert env[DOMAIN_ENV] == '23'
    assert env['PYTHONPATH'].split(os.pathsep) == ['/src/a', '/src/b', '/site']
    assert env[TRANSPORT_ENV] == 'UDPv4'
    assert env[PROFILE_ENV] == str(PROFILE)
    # Outside a source checkout nothing is put on the path.
    assert launcher_environment({'PYTHONPATH': '/site'}, 1, dds)['PYTHONPATH'] == '/site'
