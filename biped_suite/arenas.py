"""Arenas: a flat floor, and the stepped terrain of §3.4 (Fig. 9)."""

import math

import numpy as np
from dm_control import composer

from biped_suite import checks

STEP_LENGTH = 0.5     # a new step every 0.5 m (§3.4) [m].
TERRAIN_LENGTH = 35.0  # stepped track length, enough for a 30 m trial [m].
FIRST_STEP = 0.5      # x of the first step's edge; the walker starts at x = 0 [m].


class Flat(composer.Arena):
  """An infinite flat floor at z = 0, lit, with a checker texture for the cameras."""

  def _build(self, name='flat'):
    super()._build(name=name)
    self._mjcf_root.visual.headlight.set_attributes(
        ambient=[0.4, 0.4, 0.4], diffuse=[0.6, 0.6, 0.6], specular=[0.1, 0.1, 0.1])
    texture = self._mjcf_root.asset.add(
        'texture', name='grid', type='2d', builtin='checker', width=256, height=256,
        rgb1=[0.2, 0.3, 0.4], rgb2=[0.1, 0.2, 0.3], mark='edge', markrgb=[0.8, 0.8, 0.8])
    material = self._mjcf_root.asset.add(
        'material', name='grid', texture=texture, texrepeat=[1, 1], texuniform=True,
        reflectance=0.1)
    self._mjcf_root.worldbody.add(
        'geom', name='floor', type='plane', size=[0, 0, 0.05], material=material,
        contype=1, conaffinity=1, friction=[1.0, 0.005, 0.0001])
    self._mjcf_root.worldbody.add('light', name='sun', pos=[0, 0, 5], dir=[0, 0, -1],
                                  directional=True, castshadow=False)


class SteppedTerrain(Flat):
  """An ascending staircase: the ground rises by `step_height` every 0.5 m from x = 0.5 m.

  Fig. 9 shows steps of a constant height h appearing every 50 cm; we read them as a staircase
  going up (BUILD_NOTES.md). Steps are non-overlapping boxes, so a foot touches one at a time.
  Each box is as tall as its step at `max_step_height`; `set_step_height` lowers the boxes into
  the ground for a smaller height between episodes, without recompiling.
  """

  def _build(self, step_height, name='stepped_terrain', length=TERRAIN_LENGTH,
             max_step_height=None):
    """Args: step_height [m], >= 0; length [m] of the stepped track; max_step_height [m], the
    largest height `set_step_height` may set later (default: `step_height`)."""
    max_step_height = step_height if max_step_height is None else max_step_height
    checks.nonnegative('step_height', step_height, 'm')
    checks.nonnegative('max_step_height', max_step_height, 'm')
    if not length > 0:
      raise ValueError(f'length must be > 0 [m], got {length!r}')
    super()._build(name=name)
    self.max_step_height = float(max_step_height)
    self.steps = []
    for i in range(int(length / STEP_LENGTH) if max_step_height > 0 else 0):
      tallest = (i + 1) * max_step_height
      self.steps.append(self._mjcf_root.worldbody.add(
          'geom', name=f'step_{i:03d}', type='box',
          pos=[FIRST_STEP + (i + 0.5) * STEP_LENGTH, 0, tallest / 2],
          size=[STEP_LENGTH / 2, 1.0, tallest / 2], rgba=[0.4, 0.35, 0.3, 1],
          contype=1, conaffinity=1, friction=[1.0, 0.005, 0.0001]))
    self._rises = np.arange(1, len(self.steps) + 1)  # box i's top is rises[i] step heights up
    self._half_heights = np.array([box.size[2] for box in self.steps])
    self._check_height(step_height)
    self.step_height = float(step_height)
    for box, z in zip(self.steps, self._centres(step_height)):  # as compiled
      box.pos[2] = z

  def _check_height(self, step_height):
    if not (math.isfinite(step_height) and 0 <= step_height <= self.max_step_height):
      raise ValueError(f'step_height must be in [0, {self.max_step_height}] [m], got '
                       f'{step_height!r}')

  def _centres(self, step_height):
    """z of each box's centre that puts its top at its step's height [m]."""
    return self._rises * step_height - self._half_heights

  def set_step_height(self, physics, step_height):
    """Moves the boxes so that the ground rises by `step_height` [m] at every step."""
    self._check_height(step_height)
    self.step_height = float(step_height)
    if self.steps:
      physics.bind(self.steps).pos[:, 2] = self._centres(step_height)
