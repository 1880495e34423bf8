"""The reward of Eq. 2–6 and its weights.

    r = 1/(1+ω_v) · (−ω_E·|E_t − E_{t−1}| + ω_v·ẋ + f_forward + f_alive + ω_l·f_leg + ω_s·f_sym
                     + f_fall)

f_fall is ours, not the paper's: −`fall_penalty` on the step that falls, 0 by default (the
paper's reward, in which a fall costs only the episode's remaining reward).

f_sym (Eq. 7) needs the policy, so the agent computes it and adds `support_scale(ω_v)·ω_s·f_sym`;
everything else is computed here from the physics.
"""

import dataclasses

from biped_suite import checks


@dataclasses.dataclass(frozen=True)
class RewardWeights:
  """One row of Table 2 without the ω_v range.

  Attributes:
    omega_E: weight of the energy-variation penalty [1/J].
    omega_l: weight of f_leg [s/rad].
    omega_s: weight of f_sym (applied by the agent) [dimensionless].
    C1: penalty for moving backward, f_forward = −C1 [reward units].
    C2: alive bonus f_alive [reward units].
    C3: cap on |φ̇_r − φ̇_l| in f_leg [rad/s].
  """
  omega_E: float
  omega_l: float
  omega_s: float
  C1: float
  C2: float
  C3: float

  def __post_init__(self):
    for field in dataclasses.fields(self):
      checks.nonnegative(field.name, getattr(self, field.name))


def support_scale(omega_v, normalise=True):
  """The factor 1/(1+ω_v) of Eq. 2, or 1 for the ablation of Fig. 13B."""
  return 1.0 / (1.0 + omega_v) if normalise else 1.0


def f_forward(x_dot, C1, threshold=0.0):
  """Eq. 3: −C1 when ẋ [m/s] is below `threshold` (the paper: 0), else 0."""
  return -C1 if x_dot < threshold else 0.0


def f_leg(phi_r_dot, phi_l_dot, C3):
  """Eq. 6: min(|φ̇_r − φ̇_l|, C3) [rad/s]."""
  return min(abs(phi_r_dot - phi_l_dot), C3)


def f_fall(fallen, fall_penalty):
  """−`fall_penalty` [reward units] on the step that falls, else 0."""
  return -fall_penalty if fallen else 0.0


def reward_terms(weights, omega_v, x_dot, energy_change, phi_r_dot, phi_l_dot,
                 forward_threshold=0.0, fallen=False, fall_penalty=0.0):
  """Each term of Eq. 2 inside the bracket, already weighted, as a dict (f_sym excluded), and
  f_fall last."""
  return {
      'energy': -weights.omega_E * abs(energy_change),
      'velocity': omega_v * x_dot,
      'forward': f_forward(x_dot, weights.C1, forward_threshold),
      'alive': weights.C2,
      'leg': weights.omega_l * f_leg(phi_r_dot, phi_l_dot, weights.C3),
      'fall': f_fall(fallen, fall_penalty),
  }
