"""Observation noise of §3.1 (Fig. 6, Table 3): Gaussian noise on one group of s_t."""

# Observation group -> the state names it covers.
GROUPS = {
    'x_dot': ('x_dot',),
    'theta': ('theta',),
    'theta_dot': ('theta_dot',),
    'phi': ('phi_r', 'phi_l'),
    'phi_dot': ('phi_r_dot', 'phi_l_dot'),
    'h': ('h_r', 'h_l'),
    'h_dot': ('h_r_dot', 'h_l_dot'),
    'd_dot': ('d_r_dot', 'd_l_dot'),
}

# Table 3: standard deviation of the noise, in the unit of each group (m/s, rad, rad/s, m).
SIGMA = {
    'walk': {'x_dot': 0.3476, 'theta': 0.2757, 'theta_dot': 0.7986, 'h': 0.1942,
             'h_dot': 0.5596, 'phi': 0.4433, 'phi_dot': 0.9192, 'd_dot': 0.3110},
    'run': {'x_dot': 0.6743, 'theta': 0.3053, 'theta_dot': 1.0773, 'h': 0.3007,
            'h_dot': 0.9818, 'phi': 0.5628, 'phi_dot': 1.664, 'd_dot': 0.4349},
}


class GaussianNoise:
  """A composer corruptor: adds N(0, sigma²) from the environment's random state after `start`.

  `clock` is a callable returning the current simulation time [s]; before `start` [s] the
  observation passes through unchanged.
  """

  def __init__(self, sigma, start, clock):
    if not sigma >= 0:
      raise ValueError(f'sigma must be >= 0, got {sigma!r}')
    self.sigma, self.start, self._clock = float(sigma), float(start), clock

  def __call__(self, value, random_state):
    if self._clock() < self.start:
      return value
    return value + random_state.normal(0.0, self.sigma, size=value.shape)
