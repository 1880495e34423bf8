"""biped_suite: a dm_control composer domain for the passive biped of Koseki et al. (2023)."""

from biped_suite import triton_isolation

triton_isolation.preload()  # before dm_control loads a renderer; see the module's docstring

# pylint: disable=wrong-import-position

from biped_suite.observation import (ACTION_SIZE, OBSERVATION_SIZE, OMEGA_V, STATE_NAMES, X_DOT,
                                     flatten, mirror_action, mirror_observation)
from biped_suite.signals import (Energies, actuator_forces, energies, foot_contacts, h_dot,
                                 thigh_com_relative_to_hip)

__all__ = [
    'ACTION_SIZE', 'OBSERVATION_SIZE', 'OMEGA_V', 'STATE_NAMES', 'X_DOT', 'Energies',
    'actuator_forces', 'energies', 'flatten', 'foot_contacts', 'h_dot', 'mirror_action',
    'mirror_observation', 'thigh_com_relative_to_hip',
]
