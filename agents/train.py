r"""Trains SAC on the passive biped with the curriculum of Table 2.

    python -m agents.train --workdir=runs/paper --total_steps=10000000
    python -m agents.train --workdir=runs/paper --resume      # continue after a stop

Writes to --workdir: `log.csv` (one row per episode), `eval.csv` (periodic evaluation at
ω_v ∈ {0, 1, 2.5}, and the gate's verdict), `checkpoint.pt` (+ `replay.pt`) every
--checkpoint_every steps, the current actor as `policy.safetensors` + `policy.json`, and the
first evaluated actor that passes the gate as `best.safetensors` + `best.json`. A progress
line goes to stderr.

The actor's half of each update runs in a second process while this one computes the
critics' half (`agents.actor_worker`); the environment may step in another (`agents.collector`);
`--init_from` starts a run from another run's networks and replay, for fine-tuning.
"""

import csv
import dataclasses
import json
import os
import shutil
import tempfile
import time

import torch
from absl import app, flags, logging

import biped_suite
from agents import checkpoint, csvfile, evaluation, malloc, policy
from agents.actor_worker import ActorWorker
from agents.collector import Collector, CollectorProcess, unpack
from agents.experiments import gate
from agents.progress import ProgressLine, training_status
from agents.replay import Replay
from agents.sac import SAC, Config
from biped_suite import curriculum, suite

FLAGS = flags.FLAGS
flags.DEFINE_string('workdir', None, 'Folder for logs, checkpoints and the policy file.')
flags.DEFINE_integer('total_steps', 10_000_000, 'Environment steps in all (the paper: 10M).')
flags.DEFINE_integer('seed', 0, 'Seed of the environment, the networks and the replay draws.')
flags.DEFINE_enum('curriculum', 'paper', ['paper', 'scaled'],
                  'paper: Table 2 at its step counts (LP1 to 0.5M, LP2 to 3M, then LP3); '
                  'scaled: the same phase shares stretched to --total_steps.')
flags.DEFINE_enum('symmetry', 'reward', ['reward', 'loss', 'off'],
                  'f_sym (Eq. 7) added to the reward as the paper does, as an actor mirror loss '
                  '(Yu et al. 2018), or not at all.')
flags.DEFINE_bool('resume', False, 'Continue from --workdir/checkpoint.pt if it exists.')
flags.DEFINE_integer('checkpoint_every', 50_000, 'Steps between checkpoints (at episode ends).')
flags.DEFINE_integer('eval_every', 50_000, 'Steps between evaluations (at episode ends).')
flags.DEFINE_integer('learning_starts', 5_000, 'Uniform random actions before learning starts.')
flags.DEFINE_integer('replay_size', 1_000_000, 'Replay capacity: the most recent transitions.')
flags.DEFINE_integer('batch_size', 256, 'Mini-batch size.')
flags.DEFINE_integer('hidden', 100, 'Units in each of the two hidden layers.')
flags.DEFINE_float('gamma', 0.99, 'Discount γ.')
flags.DEFINE_float('alpha', 0.2, 'Entropy temperature α (initial value with --autotune).')
flags.DEFINE_bool('autotune', False, 'Tune α towards entropy −2.')
flags.DEFINE_float('tau', 0.005, 'Polyak rate of the target critics.')
flags.DEFINE_float('lr', 3e-4, 'Adam learning rate of actor and critics.')
flags.DEFINE_integer('threads', 1, 'torch threads.')
flags.DEFINE_bool('normalise', True, 'Scale the reward by 1/(1+ω_v) (False: Fig. 13B).')
flags.DEFINE_list('fixed_omega_v_range', [], 'low,high: ω_v range of LP1 and LP2 (Fig. 13C, D).')
flags.DEFINE_list('omega_v_range', [], 'low,high: ω_v range of every phase (default: Table 2).')
flags.DEFINE_float('low_command_probability', 0.0,
                   'Share of episodes at the lowest ω_v of the phase instead of a uniform draw '
                   '(0: the paper).')
flags.DEFINE_string('init_from', None,
                    'A checkpoint.pt whose networks and optimiser state start this run at step 0; '
                    'the replay.pt beside it, if any, is its replay, else the policy (not random '
                    'actions) fills one for --learning_starts steps.')
flags.DEFINE_bool('without_lp1', False, 'Drop LP1 (Fig. 13F).')
flags.DEFINE_bool('without_lp2', False, 'Drop LP2 (Fig. 13E).')
flags.DEFINE_float('forward_threshold', 0.0, 'f_forward = −C1 when ẋ is below this [m/s].')
flags.DEFINE_float('initial_speed', 0.0, 'Forward hip speed at reset [m/s].')
flags.DEFINE_float('initial_leg_split', 0.2, 'φ_r = −φ_l at reset [rad].')
flags.DEFINE_enum('hip_spring', 'leg_to_hip', ['leg_to_hip', 'leg_to_leg'], 'Hip spring layout.')
flags.DEFINE_list('step_height_range', [],
                  'low,high [m]: train every episode on the stepped terrain of §3.4 with a step '
                  'height drawn from [low, high] (default: flat ground, as the paper).')
flags.DEFINE_float('k_hip', None, 'Hip spring stiffness [N·m/rad] (default: Table 1, 25).')
flags.DEFINE_float('c_hip', None, 'Hip damping [N·m·s/rad] (default: Table 1, 2).')
flags.DEFINE_bool('gate', True,
                  'At each evaluation until one passes, run the gate (agents.experiments.gate) '
                  'on the current actor, stopping at its first failing stage; keep the first '
                  'actor that passes as best.safetensors.')
flags.DEFINE_float('progress_every', 5.0, 'Seconds between progress lines.')
flags.DEFINE_enum('collector', 'inline', ['process', 'inline'],
                  'Step the environment in this process (inline) or in a second one, beside the '
                  'learner\'s update (process). The same transitions either way.')
flags.DEFINE_enum('actor_gradients', 'process', ['process', 'inline'],
                  'Compute the actor\'s half of each update in a second process while this one '
                  'computes the critics\' (process), or both here (inline). The same numbers '
                  'either way. On 2 cores, use one second process, not both (BUILD_NOTES).')

EVAL_COMMANDS = (0.0, 1.0, 2.5)
# Flags that may change on --resume: they change no result.
SPEED_ONLY = {'collector', 'actor_gradients'}
LOG_FIELDS = ('step', 'phase', 'episode', 'omega_v', 'episode_return', 'episode_length',
              'mean_abs_x_dot', 'fell', 'critic_loss', 'actor_loss', 'q', 'entropy', 'alpha',
              'updates_per_s', 'wall_s')
EVAL_FIELDS = ('step', 'phase', 'omega_v', 'distance', 'mean_speed', 'fell', 'episode_return',
               'gate', 'time_to_gate_steps', 'time_to_gate_s')
BEST = 'best.safetensors'  # the first evaluated actor that passes the gate


def build_curriculum(flag_values):
  """Table 2 with the ablations the flags ask for."""
  schedule = curriculum.PAPER
  if flag_values.fixed_omega_v_range and flag_values.omega_v_range:
    raise ValueError('pass --fixed_omega_v_range or --omega_v_range, not both')
  if flag_values.fixed_omega_v_range:
    schedule = schedule.with_omega_v_range(_range(flag_values.fixed_omega_v_range),
                                           ('LP1', 'LP2'))
  if flag_values.omega_v_range:
    schedule = schedule.with_omega_v_range(_range(flag_values.omega_v_range), schedule.names)
  if flag_values.without_lp1:
    schedule = schedule.without('LP1')
  if flag_values.without_lp2:
    schedule = schedule.without('LP2')
  return schedule


def _range(values, what='ω_v'):
  """(low, high) from a two-item flag list."""
  if len(values) != 2:
    raise ValueError(f'a {what} range is two numbers low,high; got {values}')
  return tuple(float(v) for v in values)


class CsvLog:
  """An append-only CSV; on resume, rows past the checkpoint's step are dropped."""

  def __init__(self, path, fields, keep_until_step=None):
    self.path, self.fields = path, fields
    rows = []
    if keep_until_step is not None and os.path.exists(path):
      with open(path) as f:
        rows = [r for r in csv.DictReader(f) if int(r['step']) <= keep_until_step]
    with open(path, 'w', newline='') as f:
      writer = csv.DictWriter(f, fields)
      writer.writeheader()
      writer.writerows(rows)

  def write(self, row):
    with open(self.path, 'a', newline='') as f:
      csv.DictWriter(f, self.fields).writerow(csvfile.format_row(row))


def environment_kwargs(flag_values):
  """The task options of every environment of the run: the body, the start, the reward."""
  return dict(normalise=flag_values.normalise, forward_threshold=flag_values.forward_threshold,
              initial_speed=flag_values.initial_speed,
              initial_leg_split=flag_values.initial_leg_split, hip_spring=flag_values.hip_spring,
              k_hip=flag_values.k_hip, c_hip=flag_values.c_hip)


def task_kwargs(flag_values):
  """The `train` task's options."""
  steps = flag_values.step_height_range
  return dict(environment_kwargs(flag_values),
              low_command_probability=flag_values.low_command_probability,
              step_height_range=_range(steps, 'step height') if steps else None)


def evaluate(agent, flag_values, seed):
  """One deterministic 10 s episode at each ω_v of EVAL_COMMANDS."""
  actor = policy.Policy(agent.actor, {})
  results = []
  for omega_v in EVAL_COMMANDS:
    env = suite.load('passive_biped', 'command', task_kwargs=dict(
        random=seed, omega_v=omega_v, **environment_kwargs(flag_values)))
    results.append((omega_v, evaluation.run_episode(env, actor)))
    env.close()
  agent.actor.train()
  return results


def gate_actor(actor, workdir, run_config):
  """(passed, checks) of the gate on `actor` with the run's sidecar config, run in this
  process stage by stage until a stage fails. torch's random state is kept apart (loading the
  policy file builds networks, which draws from it), so gating changes no training number."""
  folder = tempfile.mkdtemp(dir=workdir, prefix='.gate-')
  try:
    path = os.path.join(folder, 'candidate.safetensors')
    policy.save(path, actor, run_config)
    with torch.random.fork_rng(devices=[]):
      checks, passed = gate.evaluate(path, workers=1, stop_early=True)
  finally:
    shutil.rmtree(folder)
  return passed, checks


def train(flag_values):
  """The training loop; returns the SAC agent."""
  workdir = flag_values.workdir
  os.makedirs(workdir, exist_ok=True)
  torch.set_num_threads(flag_values.threads)
  malloc.keep_freed_memory()
  torch.manual_seed(flag_values.seed)
  schedule = build_curriculum(flag_values)
  total = flag_values.total_steps
  scale_to = total if flag_values.curriculum == 'scaled' else None

  def phase_at(step):
    return schedule.phase_at(step, scale_to)

  config = Config(hidden=flag_values.hidden, gamma=flag_values.gamma, alpha=flag_values.alpha,
                  autotune=flag_values.autotune, tau=flag_values.tau, actor_lr=flag_values.lr,
                  critic_lr=flag_values.lr, batch_size=flag_values.batch_size)
  agent = SAC(biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE, config,
              mirror=(biped_suite.observation.MIRROR_OBSERVATION_PERMUTATION,
                      biped_suite.observation.MIRROR_ACTION_PERMUTATION))
  replay = Replay(flag_values.replay_size, biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE)
  run_config = {name: flag_values[name].value for name in (
      'total_steps', 'seed', 'curriculum', 'symmetry', 'learning_starts', 'replay_size',
      'batch_size', 'hidden', 'gamma', 'alpha', 'autotune', 'tau', 'lr', 'normalise',
      'fixed_omega_v_range', 'without_lp1', 'without_lp2', 'forward_threshold', 'initial_speed',
      'initial_leg_split', 'hip_spring', 'collector', 'omega_v_range', 'init_from',
      'low_command_probability', 'actor_gradients', 'k_hip', 'c_hip', 'step_height_range')}
  run_config['phases'] = [dataclasses.asdict(p) for p in schedule.phases]
  run_config = json.loads(json.dumps(run_config))  # as it reads back from a checkpoint

  step, episode, wall_before = 0, 0, 0.0
  ckpt_path = os.path.join(workdir, checkpoint.CHECKPOINT)
  replay_path = os.path.join(workdir, checkpoint.REPLAY)
  resuming = flag_values.resume and os.path.exists(ckpt_path)
  if not resuming and os.path.exists(ckpt_path):
    raise ValueError(f'{workdir} holds a checkpoint of an earlier run: pass --resume to '
                     'continue it, or use another --workdir')
  last_eval = 0
  time_to_gate = None  # {'steps', 'wall_s'} of the first actor that passed the gate
  if resuming:
    state = checkpoint.load(ckpt_path)
    # A paper-schedule run may be extended with a larger --total_steps; nothing else may change.
    extendable = {'total_steps'} if run_config['curriculum'] == 'paper' else set()
    extendable |= SPEED_ONLY
    # A flag newer than the checkpoint must be at its default.
    stored = {k: state['config'].get(k, json.loads(json.dumps(flag_values[k].default)))
              for k in run_config if k != 'phases'}
    stored['phases'] = state['config'].get('phases')
    differ = sorted(k for k in run_config if k not in extendable and stored[k] != run_config[k])
    if differ:
      raise ValueError(f'{ckpt_path} was written with other values of {differ}')
    agent.load_state_dict(state['agent'])
    step, episode, wall_before = state['step'], state['episode'], state['wall_s']
    last_eval = state.get('last_eval', step)
    time_to_gate = state.get('time_to_gate')
    torch.set_rng_state(state['torch_rng'])
    _load_replay(replay, replay_path, step)
    logging.info('resumed at step %d (episode %d)', step, episode)
  elif flag_values.init_from:
    _init_agent(agent, flag_values.init_from)
    _init_replay(replay, os.path.join(os.path.dirname(flag_values.init_from), checkpoint.REPLAY))
  with open(os.path.join(workdir, 'config.json'), 'w') as f:
    json.dump(run_config, f, indent=2)
  keep = step if resuming else None
  log = CsvLog(os.path.join(workdir, 'log.csv'), LOG_FIELDS, keep)
  eval_log = CsvLog(os.path.join(workdir, 'eval.csv'), EVAL_FIELDS, keep)
  writer = _tensorboard(workdir)

  def save_checkpoint():
    checkpoint.save(replay_path, {**replay.state_dict(), 'step': step})
    checkpoint.save(ckpt_path, {
        'agent': agent.state_dict(), 'step': step, 'episode': episode, 'last_eval': last_eval,
        'time_to_gate': time_to_gate, 'wall_s': wall_before + time.time() - start,
        'config': run_config,
        'torch_rng': torch.get_rng_state(), **collector.state()})
    policy.save(os.path.join(workdir, 'policy.safetensors'), agent.actor, run_config)

  make_collector = CollectorProcess if flag_values.collector == 'process' else Collector
  collector = make_collector(task_kwargs(flag_values), flag_values.seed, flag_values.hidden,
                             symmetry_reward=flag_values.symmetry == 'reward')
  start = time.time()
  first_step = step
  last_checkpoint = step
  progress = ProgressLine(flag_values.progress_every)

  def progress_text():
    return training_status(step, total, phase.name, episode, last_return, step - first_step,
                           time.time() - start)

  try:
    if flag_values.actor_gradients == 'process':
      agent.actor_worker = ActorWorker(agent)
    if resuming:
      collector.load_state(state)
    # Random actions until --learning_starts, as a fresh run has; a lost replay is refilled.
    # A run that starts from trained networks fills its replay with the policy's actions, or
    # learns at once from the replay it found beside them.
    refill_until = (max(step, flag_values.learning_starts) if len(replay)
                    else step + flag_values.learning_starts)
    if flag_values.init_from and len(replay) and not resuming:
      refill_until = step
    uniform_until = 0 if flag_values.init_from else refill_until
    phase = phase_at(step)
    collector.set_phase(phase)
    agent.symmetry_loss_weight = phase.weights.omega_s if flag_values.symmetry == 'loss' else 0.0
    collector.reset()
    collector.request(step < uniform_until, agent.actor_parameters)
    ep_return, ep_length, ep_speed, metrics = 0.0, 0, 0.0, {}
    window_start, window_updates, last_return = time.time(), 0, None

    def take_step():
      """The transition of the step requested, added to the replay, and whether the batch of
      its update is prepared (not before learning starts)."""
      transition = unpack(collector.result())
      replay.add(*transition[:5])
      updating = step + 1 >= refill_until
      if updating:
        agent.prepare_update(*replay.sample(config.batch_size))
      return transition, updating

    def take_step_ahead():
      nonlocal ahead
      ahead = take_step()

    ahead = None  # step t + 1's take_step(), run during update t (`finish_update(meanwhile)`)
    while step < total:
      (obs, action, reward, next_obs, discount, last), updating = ahead or take_step()
      ahead = None
      step += 1
      if updating:  # the actor worker starts on update t ...
        agent.start_update()
      stepping = not last and step < total
      if stepping:  # ... while step t + 1 runs, on the actor before update t
        collector.request(step < uniform_until, agent.actor_parameters)
      if updating:
        metrics = agent.finish_update(meanwhile=take_step_ahead if stepping else None)
        window_updates += 1
      ep_return += reward
      ep_length += 1
      ep_speed += abs(float(next_obs[0]))

      if last:
        episode += 1
        now = time.time()
        row = dict(step=step, phase=phase.name, episode=episode, omega_v=float(obs[-1]),
                   episode_return=ep_return, episode_length=ep_length,
                   mean_abs_x_dot=ep_speed / ep_length, fell=int(discount == 0),
                   alpha=float(agent.alpha), updates_per_s=window_updates / (now - window_start),
                   wall_s=wall_before + now - start,
                   **{k: float(v) for k, v in metrics.items()})
        log.write(row)
        if writer is not None:
          for key in ('episode_return', 'episode_length', 'mean_abs_x_dot', 'alpha', *metrics):
            writer.add_scalar(key, row[key], step)
        last_return = ep_return
        window_start, window_updates = now, 0
        ep_return, ep_length, ep_speed = 0.0, 0, 0.0
        if step - last_eval >= flag_values.eval_every or step >= total:
          time_to_gate = evaluate_and_gate(agent, flag_values, run_config, eval_log, step,
                                           phase.name, time_to_gate,
                                           wall_before + time.time() - start)
          last_eval = step
        if step - last_checkpoint >= flag_values.checkpoint_every or step >= total:
          save_checkpoint()
          last_checkpoint = step
        new_phase = phase_at(step)
        if new_phase != phase:
          logging.info('step %d: %s -> %s', step, phase.name, new_phase.name)
          phase = new_phase
          collector.set_phase(phase)
          if flag_values.symmetry == 'loss':
            agent.symmetry_loss_weight = phase.weights.omega_s
        if step < total:
          collector.reset()
          collector.request(step < uniform_until, agent.actor_parameters)

      progress.show(progress_text, force=step >= total)
    if last_eval < step:  # the run ended mid-episode: its final actor is evaluated too
      time_to_gate = evaluate_and_gate(agent, flag_values, run_config, eval_log, step,
                                       phase.name, time_to_gate,
                                       wall_before + time.time() - start)
      last_eval = step
    if step - last_checkpoint > 0:
      save_checkpoint()  # mid-episode: extending a finished run starts a new episode here
  finally:
    try:
      collector.close()
    finally:
      if agent.actor_worker is not None:
        agent.actor_worker.close()
        agent.actor_worker = None
    progress.close()
    if writer is not None:
      writer.close()
  return agent


def evaluate_and_gate(agent, flag_values, run_config, eval_log, step, phase_name, time_to_gate,
                      wall_s):
  """One evaluation at `step`: the gate on the actor until one has passed (then its
  `best.safetensors`), and one 10 s episode per EVAL_COMMANDS, into eval.csv. Returns the
  run's time_to_gate, None until the gate has passed."""
  verdict = ''
  if flag_values.gate and time_to_gate is None:
    passed, checks = gate_actor(agent.actor, flag_values.workdir, run_config)
    verdict = 'pass' if passed else 'fail: ' + ', '.join(
        f'{c.name} ({c.start})' for c in checks if not c.passed)
    if passed:
      time_to_gate = {'steps': step, 'wall_s': round(wall_s)}
      policy.save(os.path.join(flag_values.workdir, BEST), agent.actor, run_config,
                  {'time_to_gate': time_to_gate, 'gate': gate.table(checks)})
      logging.info('step %d: the gate passes; %s written', step, BEST)
  for command, result in evaluate(agent, flag_values, flag_values.seed):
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


def main(argv):
  del argv
  if not FLAGS.workdir:
    raise app.UsageError('--workdir is required')
  train(FLAGS)


if __name__ == '__main__':
  app.run(main)
