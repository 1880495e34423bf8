"""The training loop: SAC on the passive biped with the curriculum of Table 2, updates beside
each environment step (one, by default), with periodic evaluations, the gate, checkpoints and
logs (`python -m agents.train` runs it).

The actor's half of each update runs in a second process while this one computes the
critics' half (`agents.learner.actor_worker`); the environment may step in another
(`agents.training.collector`); `--init_from` starts a run from another run's networks and
replay, for fine-tuning.
"""

import dataclasses
import json
import os
import time

import torch
from absl import logging

import biped_suite
from agents import policy
from agents.episode import run_episode
from agents.experiments import gate
from agents.learner import malloc
from agents.learner.actor_worker import ActorWorker, Updates
from agents.learner.crossq import CrossQ
from agents.learner.replay import Replay
from agents.learner.sac import SAC, Config
from agents.records import checkpoint, csv_log, machine
from agents.records.progress import Clock, ProgressLine, training_status
from agents.training import options
from agents.training.collector import Collector, CollectorProcess, unpack
from biped_suite import curriculum, suite

EVAL_COMMANDS = (0.0, 1.0, 2.5)
UNRECORDED = 'not recorded'  # the CPUs of a checkpoint written before a run kept them
LOG_FIELDS = ('step', 'phase', 'episode', 'omega_v', 'episode_return', 'episode_length',
              'mean_abs_x_dot', 'fell', 'critic_loss', 'actor_loss', 'q', 'entropy', 'alpha',
              'updates_per_s', 'wall_s')
# What TensorBoard gets of each log.csv row, besides the update's metrics.
EPISODE_SCALARS = ('episode_return', 'episode_length', 'mean_abs_x_dot', 'alpha')
EVAL_FIELDS = ('step', 'phase', 'omega_v', 'distance', 'mean_speed', 'fell', 'episode_return',
               'gate', 'time_to_gate_steps', 'time_to_gate_s')
BEST = 'best.safetensors'  # the first evaluated actor that passes the gate


def build_curriculum(args):
  """Table 2 with the ablations `args` ask for."""
  schedule = curriculum.PAPER
  if args.phase_ends:
    schedule = schedule.with_end_steps((*args.phase_ends, args.total_steps))
  if args.omega_v_range and (args.fixed_omega_v_range or args.lp3_omega_v_range):
    raise ValueError('--omega_v_range sets every phase: pass it or --fixed_omega_v_range and '
                     '--lp3_omega_v_range, not both')
  for omega_v_range, names in ((args.fixed_omega_v_range, ('LP1', 'LP2')),
                               (args.lp3_omega_v_range, ('LP3',)),
                               (args.omega_v_range, schedule.names)):
    if omega_v_range:
      schedule = schedule.with_omega_v_range(omega_v_range, names)
  if args.low_command_probability:
    schedule = schedule.with_low_commands(args.low_command_probability, schedule.names)
  if args.lp3_low_command_probability is not None:
    schedule = schedule.with_low_commands(args.lp3_low_command_probability, ('LP3',))
  if args.lp3_initial_speed_range:
    schedule = schedule.with_initial_speeds(args.lp3_initial_speed_range, ('LP3',))
  if args.command_switch_probability:
    first = schedule.names.index(args.command_switch_from)
    schedule = schedule.with_command_switches(args.command_switch_probability,
                                              schedule.names[first:])
  if args.without_lp1:
    schedule = schedule.without('LP1')
  if args.without_lp2:
    schedule = schedule.without('LP2')
  return schedule


def task_kwargs(args):
  """The `train` task's options."""
  return dict(args.task_options(), step_height_range=args.step_height_range or None,
              initial_speed_range=args.initial_speed_range or None)


def evaluate(agent, args):
  """One deterministic 10 s episode at each ω_v of EVAL_COMMANDS."""
  actor = policy.Policy(agent.evaluated_actor, {})
  results = []
  for omega_v in EVAL_COMMANDS:
    env = suite.load('passive_biped', 'command', task_kwargs=dict(
        random=args.seed, omega_v=omega_v, **args.task_options()))
    results.append((omega_v, run_episode(env, actor)))
    env.close()
  agent.evaluated_actor.train()
  return results


def train(args):
  """Trains with the `options.RunOptions` `args`; returns the SAC agent."""
  run = Run(args)
  try:
    run.loop()
  finally:
    run.close()
  return run.agent


def build(args):
  """Sets torch's threads and seed, then builds the run's curriculum, agent, replay and
  recorded config, restored from the checkpoint on --resume. Returns them and the
  checkpoint's state ({} for a new run)."""
  schedule = build_curriculum(args)  # checks the ranges before anything is written
  os.makedirs(args.workdir, exist_ok=True)
  torch.set_num_threads(args.threads)
  malloc.keep_freed_memory()
  torch.manual_seed(args.seed)
  agent = build_agent(args)
  replay = Replay(args.replay_size, biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE,
                  n_step=args.n_step, gamma=args.gamma)
  run_config = json.loads(json.dumps({  # as it reads back from a checkpoint
      **args.recorded(), 'phases': [dataclasses.asdict(p) for p in schedule.phases]}))
  return schedule, agent, replay, run_config, restore(args, agent, replay, run_config) or {}


def build_agent(args):
  """The learner of `args` (SAC, or SAC with CrossQ's critics), with the biped's mirror
  maps."""
  config = Config(hidden=args.hidden, gamma=args.gamma, alpha=args.alpha,
                  autotune=args.autotune, tau=args.tau, actor_lr=args.lr, critic_lr=args.lr,
                  batch_size=args.batch_size, actor_average_rate=args.actor_average_rate,
                  critic_layer_norm=args.critic_layer_norm)
  return (CrossQ if args.crossq else SAC)(
      biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE, config,
      mirror=(biped_suite.observation.MIRROR_OBSERVATION_PERMUTATION,
              biped_suite.observation.MIRROR_ACTION_PERMUTATION))


def restore(args, agent, replay, run_config):
  """The checkpoint's state, loaded into `agent` and `replay`, on --resume; else None, after
  loading the --init_from networks and replay if given."""
  ckpt_path = os.path.join(args.workdir, checkpoint.CHECKPOINT)
  exists = os.path.exists(ckpt_path)
  if exists and not args.resume:
    raise ValueError(f'{args.workdir} holds a checkpoint of an earlier run: pass --resume '
                     'to continue it, or use another --workdir')
  if not exists:
    if args.init_from:
      _init_agent(agent, args.init_from)
      _init_replay(replay, os.path.join(os.path.dirname(args.init_from), checkpoint.REPLAY))
    return None
  state = checkpoint.load(ckpt_path)
  # A paper-schedule run may be extended with a larger --total_steps; nothing else may change.
  extendable = {'total_steps'} if args.curriculum == 'paper' else set()
  # Options and phase fields that a checkpoint predates take their defaults, the paper's;
  # before phases had a low-command share, the run's share was every phase's.
  recorded = options.from_recorded(state['config'])
  stored = {**recorded.recorded(), 'phases': [
      dataclasses.asdict(curriculum.Phase(**{
          'low_command_probability': recorded.low_command_probability, **p}))
      for p in state['config'].get('phases', [])]}
  differ = sorted(k for k in run_config if k not in extendable | options.SPEED_OPTIONS
                  and stored[k] != run_config[k])
  if differ:
    raise ValueError(f'{ckpt_path} was written with other values of {differ}')
  agent.load_state_dict(state['agent'])
  torch.set_rng_state(state['torch_rng'])
  _load_replay(replay, os.path.join(args.workdir, checkpoint.REPLAY), state['step'])
  logging.info('resumed at step %d (episode %d)', state['step'], state['episode'])
  return state


def warm_up(args, step, replay_size, restored):
  """(refill_until, uniform_until): the steps until which the replay fills without updates,
  and until which the actions are uniformly random.

  A fresh run takes --learning_starts random actions; a lost replay is refilled. A run that
  starts from trained networks fills its replay with the policy's actions, or learns at once
  from the replay it found beside them.
  """
  refill_until = max(step, args.learning_starts) if replay_size else step + args.learning_starts
  if args.init_from and replay_size and not restored:
    refill_until = step
  return refill_until, 0 if args.init_from else refill_until


class Stepper:
  """The environment side of the loop: requests each step from the collector, adds its
  transition to the replay, and prepares the update on a new batch once learning starts
  (`warm_up`)."""

  def __init__(self, args, agent, replay, state, step):
    """The collector of `args` (restored from the checkpoint `state`, if any), and `agent`'s
    `Updates`, with the actor worker if `args` ask for it."""
    make_collector = CollectorProcess if args.collector == 'process' else Collector
    self.collector = make_collector(task_kwargs(args), args.seed, args.hidden,
                                    symmetry_reward=args.symmetry == 'reward')
    self.updates = None
    split = args.actor_gradients == 'process' and agent.SPLIT_UPDATE
    if args.actor_gradients == 'process' and not split:
      logging.info('this update runs in one process; --actor_gradients=process changes nothing')
    try:
      self.updates = Updates(agent, ActorWorker(agent) if split else None)
      if state:
        self.collector.load_state(state)
    except BaseException:
      self.close()
      raise
    self.replay, self.agent, self.batch_size = replay, agent, args.batch_size
    self.symmetry_loss = args.symmetry == 'loss'
    self.updates_per_step = args.updates_per_step
    self.refill_until, self.uniform_until = warm_up(args, step, len(replay), bool(state))
    self.ahead = None  # step t + 1's `_take`, run during update t

  def set_phase(self, phase):
    """The curriculum phase of the next episodes: its reward weights, ω_v range and ω_s."""
    self.collector.set_phase(phase)
    self.agent.symmetry_loss_weight = phase.weights.omega_s if self.symmetry_loss else 0.0

  def start_episode(self, step):
    self.collector.reset()
    self._request(step)

  def advance(self, step, total):
    """Takes step t, the one after `step`, and runs its update t once learning has started
    (with --updates_per_step = k, k updates on new batches, the last of them update t).
    Unless the episode or the run ends, it requests step t + 1 (acted on with the parameters
    before update t) and takes it while update t finishes. Returns (transition, update t's
    metrics or None)."""
    transition, updating = self._take(step)
    step += 1
    if updating:
      for _ in range(self.updates_per_step - 1):
        self.updates.start()
        self.updates.finish()
        self.updates.prepare(*self.replay.sample(self.batch_size))
      self.updates.start()
    last = transition[-1]
    stepping = not last and step < total
    if stepping:
      self._request(step)
    if not updating:
      return transition, None
    return transition, self.updates.finish(
        meanwhile=(lambda: self._take_ahead(step)) if stepping else None)

  def _request(self, step):
    """Asks for the step after `step`, with the current actor or uniformly random."""
    self.collector.request(step < self.uniform_until, self.agent.actor_parameters)

  def _take(self, step):
    """(transition, whether its update is prepared) of the step after `step`: the one taken
    ahead, if any, else the one requested."""
    if self.ahead is not None:
      taken, self.ahead = self.ahead, None
      return taken
    transition = unpack(self.collector.result())
    self.replay.add(*transition)
    updating = step + 1 >= self.refill_until
    if updating:
      self.updates.prepare(*self.replay.sample(self.batch_size))
    return transition, updating

  def _take_ahead(self, step):
    """`_take(step)` now, while an update is in flight; the next `_take` returns it."""
    self.ahead = self._take(step)

  def close(self):
    try:
      self.collector.close()
    finally:
      if self.updates is not None:
        self.updates.close()


@dataclasses.dataclass
class EpisodeStats:
  """What log.csv says of the episode under way: its return, length, mean |ẋ| [m/s], and the
  learner's updates per wall second."""
  episode_return: float = 0.0
  episode_length: int = 0
  abs_x_dot: float = 0.0  # summed over steps
  updates: int = 0
  start: float = dataclasses.field(default_factory=time.time)

  def add(self, reward, next_obs, updates):
    """One environment step, its `reward`, its next observation and the updates run with it."""
    self.episode_return += reward
    self.episode_length += 1
    self.abs_x_dot += abs(float(next_obs[biped_suite.X_DOT]))
    self.updates += updates

  def row(self):
    return dict(episode_return=self.episode_return, episode_length=self.episode_length,
                mean_abs_x_dot=self.abs_x_dot / self.episode_length,
                updates_per_s=self.updates / (time.time() - self.start))


class Run:
  """One training run: the agent and its replay, the environment, the logs and counters,
  restored from the checkpoint on --resume."""

  def __init__(self, args):
    self.args = args
    self.schedule, self.agent, replay, self.run_config, state = build(args)
    self.scale_to = args.total_steps if args.curriculum == 'scaled' else None
    self.step, self.episode = state.get('step', 0), state.get('episode', 0)
    self.last_eval = state.get('last_eval', self.step)
    self.time_to_gate = state.get('time_to_gate')  # {'steps', 'wall_s'} of the first pass
    # The CPUs that trained it, in order of first use: its wall times compare only on one. A
    # checkpoint written before they were recorded names its CPU UNRECORDED.
    self.cpus, here = state.get('cpus', [UNRECORDED] if state else []), machine.cpu()
    if here not in self.cpus:
      self.cpus.append(here)
    self.files = RunFiles(args.workdir, self.run_config, self.step if state else None)
    self.clock = Clock(state.get('wall_s', 0.0))  # before the second processes start
    try:
      self.stepper = Stepper(args, self.agent, replay, state, self.step)
    except BaseException:
      self.files.close()
      raise
    self.last_checkpoint = self.step
    self.phase, self.last_return = None, None
    self.progress = ProgressLine(args.progress_every)

  def loop(self):
    """Steps, updates and logs until the run is `done`: --updates_per_step updates per
    environment step."""
    total, stepper = self.args.total_steps, self.stepper
    self._enter_phase()
    stepper.start_episode(self.step)
    episode, metrics = EpisodeStats(), {}
    while not self.done():
      (obs, _, reward, next_obs, discount, last), update = stepper.advance(self.step, total)
      self.step += 1
      metrics = metrics if update is None else update
      episode.add(reward, next_obs, 0 if update is None else stepper.updates_per_step)
      if last:
        self._log_episode(episode, float(obs[biped_suite.OMEGA_V]), discount, metrics)
        episode = EpisodeStats()
      if last or self.step >= total:  # a run may end mid-episode
        self._evaluate_and_checkpoint()
      if last and not self.done():
        self._enter_phase()
        stepper.start_episode(self.step)
      self.progress.show(self._progress_text, force=self.done())

  def done(self):
    """Whether the run has ended: at --total_steps, or with --stop_at_gate once an evaluated
    actor has passed the gate (at an episode end)."""
    return (self.step >= self.args.total_steps
            or self.args.stop_at_gate and self.time_to_gate is not None)

  def _enter_phase(self):
    """The curriculum phase at this step, for the next episode."""
    phase = self.schedule.phase_at(self.step, self.scale_to)
    if phase != self.phase:
      if self.phase is not None:
        logging.info('step %d: %s -> %s', self.step, self.phase.name, phase.name)
      self.phase = phase
      self.stepper.set_phase(phase)

  def _log_episode(self, episode, omega_v, discount, metrics):
    self.episode += 1
    row = dict(step=self.step, phase=self.phase.name, episode=self.episode, omega_v=omega_v,
               **episode.row(), fell=int(discount == 0), alpha=float(self.agent.alpha),
               wall_s=self.clock.wall_s(), **{k: float(v) for k, v in metrics.items()})
    self.files.log_episode(row, (*EPISODE_SCALARS, *metrics))
    self.last_return = episode.episode_return

  def _evaluate_and_checkpoint(self):
    """At an episode end, or the run's end: evaluates and checkpoints when they are due."""
    final = self.step >= self.args.total_steps
    if due(self.step, self.last_eval, self.args.eval_every, final):
      self.time_to_gate = evaluate_and_gate(self.agent, self.args, self.run_config, self.step,
                                            self.phase.name, self.time_to_gate, self.clock.wall_s(),
                                            self.cpus, self.files.eval_log)
      self.last_eval = self.step
    if due(self.step, self.last_checkpoint, self.args.checkpoint_every, final or self.done()):
      self.files.save_checkpoint(self.stepper.replay, self.agent.evaluated_actor, {
          'agent': self.agent.state_dict(), 'step': self.step, 'episode': self.episode,
          'last_eval': self.last_eval, 'time_to_gate': self.time_to_gate, 'cpus': self.cpus,
          'wall_s': self.clock.wall_s(), 'config': self.run_config,
          'torch_rng': torch.get_rng_state(), **self.stepper.collector.state()})
      self.last_checkpoint = self.step

  def _progress_text(self):
    return training_status(self.step, self.args.total_steps, self.phase.name, self.episode,
                           self.last_return, *self.clock.since_first_step(self.step))

  def close(self):
    self.stepper.close()
    self.progress.close()
    self.files.close()


class RunFiles:
  """The work folder's files: config.json, log.csv (and TensorBoard's events when it is
  installed), eval.csv, and the checkpoint with its replay and the current policy. On resume
  (`keep_until_step` given), the logs keep their rows to that step."""

  def __init__(self, workdir, run_config, keep_until_step):
    self.workdir, self.run_config = workdir, run_config
    with open(os.path.join(workdir, 'config.json'), 'w') as f:
      json.dump(run_config, f, indent=2)
    self.log = csv_log.Log(os.path.join(workdir, 'log.csv'), LOG_FIELDS, keep_until_step)
    self.eval_log = csv_log.Log(os.path.join(workdir, 'eval.csv'), EVAL_FIELDS, keep_until_step)
    self.writer = _tensorboard(workdir)

  def log_episode(self, row, scalars):
    """Appends `row` to log.csv, and its `scalars` to TensorBoard."""
    self.log.write(row)
    if self.writer is not None:
      for key in scalars:
        self.writer.add_scalar(key, row[key], row['step'])

  def save_checkpoint(self, replay, actor, state):
    """The replay (first), the checkpoint `state`, then the actor's policy file."""
    checkpoint.save(os.path.join(self.workdir, checkpoint.REPLAY),
                    {**replay.state_dict(), 'step': state['step']})
    checkpoint.save(os.path.join(self.workdir, checkpoint.CHECKPOINT), state)
    policy.save(os.path.join(self.workdir, 'policy.safetensors'), actor, self.run_config)

  def close(self):
    if self.writer is not None:
      self.writer.close()


def due(step, last, every, final):
  """Whether an evaluation or checkpoint last made at step `last` is due at `step`: `every`
  steps later, or at the run's end (`final`)."""
  return step - last >= every or (final and last < step)


def evaluate_and_gate(agent, args, run_config, step, phase_name, time_to_gate, wall_s, cpus,
                      eval_log):
  """One evaluation at `step`: the gate on the actor until one has passed (then its
  `best.safetensors`, whose sidecar names the `cpus` that trained it), and one 10 s episode
  per EVAL_COMMANDS, into `eval_log`. Returns the run's time_to_gate, None until the gate has
  passed."""
  verdict = ''
  if args.gate and time_to_gate is None:
    checks, passed = gate.evaluate_actor(agent.evaluated_actor, run_config, workers=1,
                                         stop_early=True, folder=args.workdir)
    failed = [c for c in checks if not c.passed]
    verdict = 'pass' if passed else 'fail: ' + ', '.join(f'{c.name} ({c.start})' for c in failed)
    for c in failed:  # eval.csv names the check; the log says why it failed
      logging.info('step %d: the gate fails %s (%s): %s', step, c.name, c.start, c.detail)
    if passed:
      time_to_gate = {'steps': step, 'wall_s': round(wall_s)}
      policy.save(os.path.join(args.workdir, BEST), agent.evaluated_actor, run_config,
                  {'time_to_gate': time_to_gate, 'cpus': cpus, 'gate': gate.table(checks)})
      logging.info('step %d: the gate passes; %s written', step, BEST)
  for command, result in evaluate(agent, args):
    eval_log.write(dict(step=step, phase=phase_name, omega_v=command, distance=result.distance,
                        mean_speed=result.mean_speed, fell=int(result.fell),
                        episode_return=result.episode_return, gate=verdict,
                        **_gate_columns(time_to_gate)))
  return time_to_gate


def _gate_columns(time_to_gate):
  """eval.csv's time-to-gate cells: empty until the gate has passed."""
  if time_to_gate is None:
    return {'time_to_gate_steps': '', 'time_to_gate_s': ''}
  return {'time_to_gate_steps': time_to_gate['steps'], 'time_to_gate_s': time_to_gate['wall_s']}


def _init_agent(agent, path):
  """Loads the networks, optimiser and α of the checkpoint at `path` into `agent`."""
  state = checkpoint.load(path)
  try:
    agent.load_state_dict(state['agent'])
  except (KeyError, RuntimeError) as e:
    raise ValueError(f'{path} does not hold an agent of this size: {e}') from e
  logging.info('networks from %s (step %d)', path, state.get('step', -1))


def _init_replay(replay, path):
  """Fills `replay` with the most recent transitions of the `replay.pt` beside an --init_from
  checkpoint, if there is one."""
  if not os.path.exists(path):
    logging.info('no %s: the policy fills the replay first', path)
    return
  try:
    replay.load_recent(checkpoint.load(path))
  except (checkpoint.CheckpointError, ValueError, KeyError) as e:
    logging.warning('%s not used (%s): the policy fills the replay first', path, e)
    return
  logging.info('replay from %s (%d transitions)', path, len(replay))


def _load_replay(replay, path, step):
  """Fills `replay` from `path` if it is there, whole, and from the checkpoint's `step`."""
  if not os.path.exists(path):
    logging.warning('no %s: continuing with a refilled replay buffer', path)
    return
  try:
    state = checkpoint.load(path)
  except checkpoint.CheckpointError as e:
    logging.warning('%s; continuing with a refilled replay buffer', e)
    return
  if state.get('step', step) != step:  # killed between the replay and the checkpoint write
    logging.warning('%s is from step %d, the checkpoint from %d: continuing with a refilled '
                    'replay buffer', path, state['step'], step)
    return
  replay.load_state_dict(state)


def _tensorboard(workdir):
  """A TensorBoard writer when tensorboard is installed, else None."""
  try:
    from torch.utils.tensorboard import SummaryWriter  # pylint: disable=g-import-not-at-top
  except ImportError:
    return None
  return SummaryWriter(os.path.join(workdir, 'tensorboard'))
