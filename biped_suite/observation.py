"""The policy input s_t ∈ R^14 of §2.3.1 and its mirror image Ψ_o; the action mirror Ψ_a."""

import numpy as np

# s_t = {ẋ, θ, θ̇, h_r, ḣ_r, h_l, ḣ_l, φ_r, φ̇_r, φ_l, φ̇_l, ḋ_r, ḋ_l, ω_v}, in this order.
STATE_NAMES = ('x_dot', 'theta', 'theta_dot', 'h_r', 'h_r_dot', 'h_l', 'h_l_dot',
               'phi_r', 'phi_r_dot', 'phi_l', 'phi_l_dot', 'd_r_dot', 'd_l_dot', 'omega_v')
OBSERVATION_SIZE = len(STATE_NAMES)
X_DOT = STATE_NAMES.index('x_dot')      # index of ẋ [m/s] in s_t
OMEGA_V = STATE_NAMES.index('omega_v')  # index of the command ω_v in s_t
ACTION_SIZE = 2  # (a_r, a_l) ∈ [-1, 1]^2

# Ψ_o: exchange every right-leg entry with its left-leg twin; ẋ, θ, θ̇, ω_v stay.
MIRROR_OBSERVATION_PERMUTATION = np.array(
    [STATE_NAMES.index(name.replace('_r', '_#').replace('_l', '_r').replace('_#', '_l'))
     for name in STATE_NAMES])
MIRROR_ACTION_PERMUTATION = np.array([1, 0])  # Ψ_a: (a_r, a_l) -> (a_l, a_r)


def key_name(key):
  """The state name of an observation key, e.g. 'passive_biped/x_dot' -> 'x_dot'."""
  return key.rsplit('/', 1)[-1]


def flatten(observation):
  """s_t as a float64 array of shape (14,) from a TimeStep's observation dict."""
  values = {key_name(key): value for key, value in observation.items()}
  missing = [name for name in STATE_NAMES if name not in values]
  if missing:
    raise ValueError(f'observation lacks {missing}; it has {sorted(values)}')
  state = np.concatenate([np.asarray(values[name], np.float64).reshape(-1)
                          for name in STATE_NAMES])
  if state.shape != (OBSERVATION_SIZE,):
    raise ValueError(f'each of {STATE_NAMES} must be a scalar; together they have shape '
                     f'{state.shape}')
  return state


def mirror_observation(state):
  """Ψ_o(s): s with the right and left legs exchanged; works on (..., 14) arrays."""
  state = np.asarray(state)
  if state.shape[-1:] != (OBSERVATION_SIZE,):
    raise ValueError(f'expected a (..., {OBSERVATION_SIZE}) state, got shape {state.shape}')
  return state[..., MIRROR_OBSERVATION_PERMUTATION]


def mirror_action(action):
  """Ψ_a(a): (a_r, a_l) -> (a_l, a_r); works on (..., 2) arrays."""
  action = np.asarray(action)
  if action.shape[-1:] != (ACTION_SIZE,):
    raise ValueError(f'expected a (..., {ACTION_SIZE}) action, got shape {action.shape}')
  return action[..., MIRROR_ACTION_PERMUTATION]
