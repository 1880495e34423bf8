"""Learner speed against a baseline in the same run: `python -m agents.benchmark`.

Prints SAC updates/s of this agent at the paper's sizes (14-dim state, 2 actions, two hidden
layers of 100, batch 256), the same for stable-baselines3's SAC with identical sizes when the
`bench` extra is installed, end-to-end training steps/s of `agents.train` on the `train` task
(one environment step + one update per step) in each layout of its second processes (the
collector's and the actor worker's, `--collector` and `--actor_gradients`), and the ratios;
also the collector's cost per control step and a replay draw from a full 1M buffer. These
are the paper's SAC (`--recipe=paper`). stable-baselines3 runs at 1 and 2 torch threads (the
actor worker uses both cores) and the better one is the baseline; `--threads` sets torch
threads for the rest; glibc's malloc keeps freed memory (`agents.learner.malloc`) for all, as
in training.

For the default recipe it prints the update alone (with its mirror loss and averaged actor;
with `--critic_layer_norm`; and with `--crossq`, in one process) against training in LP3, and
so the share of training's wall time spent outside the updates. `--rounds=N` measures only
the learners' updates, in N interleaved rounds. `--run=DIR` reads instead a
run's own logs: the pauses at its evaluations (the 10 s episodes, the gate, the checkpoint)
and their share of its wall time.
"""

import csv
import os
import tempfile
import time

import numpy as np
import torch
from absl import flags

from agents import command_line
from agents.learner import crossq, malloc
from agents.learner.actor_worker import ActorWorker, Updates
from agents.learner.replay import Replay
from agents.learner.sac import SAC, Config
from agents.training import loop, options
from agents.training.collector import Collector
from biped_suite import ACTION_SIZE, OBSERVATION_SIZE, curriculum

OBS, ACT, HIDDEN, BATCH = OBSERVATION_SIZE, ACTION_SIZE, Config.hidden, Config.batch_size
PAUSE_BASELINE_EPISODES = 20  # episodes whose rate an evaluation's pause is measured against


def define_flags():
  """The binary's flags; defined when it runs, not at import, beside agents.train's in one
  process (the tests import both)."""
  flags.DEFINE_integer('updates', 1000, 'Updates per measurement.')
  flags.DEFINE_integer('train_steps', 5000, 'Steps of the end-to-end measurement.')
  flags.DEFINE_integer('threads', 1, 'torch threads of this process (the learner).')
  flags.DEFINE_integer('rounds', 0, "With N ≥ 1, measure only the learners' updates, in N "
                       'interleaved rounds, and print each one\'s median and range.')
  flags.DEFINE_string('run', None, 'A training work folder: report its evaluation pauses from '
                      'log.csv and eval.csv, and measure nothing.')


def this_agent_rate(updates, with_worker, agent=None):
  """Updates/s of `agent` (default: the paper's `agents.learner.sac.SAC`) on random batches,
  with an `ActorWorker` process when `with_worker`. Back-to-back updates leave nothing to
  overlap, so this side mostly claims the TD target and the worker computes the actor's
  gradients only."""
  agent = SAC(OBS, ACT) if agent is None else agent
  runner = Updates(agent, ActorWorker(agent) if with_worker else None)
  try:
    return _updates_per_s(runner, updates)
  finally:
    runner.close()


def _updates_per_s(agent, updates):
  """Updates/s of `agent` (an object with `update(batch)`) on one fixed random batch, after
  20 to warm up."""
  g = torch.Generator().manual_seed(0)
  data = (torch.randn(BATCH, OBS, generator=g), torch.rand(BATCH, ACT, generator=g) * 2 - 1,
          torch.randn(BATCH, generator=g), torch.randn(BATCH, OBS, generator=g),
          torch.ones(BATCH))
  for _ in range(20):
    agent.update(*data)
  start = time.perf_counter()
  for _ in range(updates):
    agent.update(*data)
  return updates / (time.perf_counter() - start)


def collector_step_ms(steps):
  """Milliseconds per control step of an inline `Collector` on `train` with actor actions
  and f_sym (LP3), the work a collector process does beside the learner."""
  collector = Collector({}, seed=0, hidden=HIDDEN, symmetry_reward=True)
  collector.set_phase(curriculum.PAPER.phases[-1])
  collector.reset()
  parameters = torch.zeros(collector.actor_size)
  start = time.perf_counter()
  for _ in range(steps):
    collector.request(False, parameters)
    if collector.result()[-1]:  # the episode ended
      collector.reset()
  collector.close()
  return (time.perf_counter() - start) / steps * 1e3


def replay_sample_ms(draws, capacity=1_000_000):
  """Milliseconds per batch drawn from a full replay of the paper's size."""
  replay = Replay(capacity, OBS, ACT)
  replay.size = capacity
  start = time.perf_counter()
  for _ in range(draws):
    replay.sample(BATCH)
  return (time.perf_counter() - start) / draws * 1e3


def stable_baselines3_rates(updates, thread_counts):
  """{threads: updates/s} of one stable-baselines3 SAC with the same sizes, at each of
  `thread_counts` torch threads in turn, or None when it is not installed."""
  try:
    import gymnasium as gym  # pylint: disable=g-import-not-at-top
    from stable_baselines3 import SAC as SB3SAC  # pylint: disable=g-import-not-at-top
  except ImportError:
    return None

  class Dummy(gym.Env):
    observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (ACT,), np.float32)

    def reset(self, seed=None, options=None):
      return np.zeros(OBS, np.float32), {}

    def step(self, action):
      return np.random.randn(OBS).astype(np.float32), 0.0, False, False, {}

  model = SB3SAC('MlpPolicy', Dummy(), batch_size=BATCH, ent_coef=0.2, buffer_size=10_000,
                 policy_kwargs={'net_arch': [HIDDEN, HIDDEN]}, device='cpu', verbose=0)
  model.learn(total_timesteps=BATCH + 200)  # fills the buffer and builds the optimisers
  before = torch.get_num_threads()
  rates = {}
  try:
    for threads in thread_counts:
      torch.set_num_threads(threads)
      model.train(gradient_steps=20, batch_size=BATCH)
      start = time.perf_counter()
      model.train(gradient_steps=updates, batch_size=BATCH)
      rates[threads] = updates / (time.perf_counter() - start)
  finally:
    torch.set_num_threads(before)
  return rates


def recipe_agent(**overrides):
  """The default recipe's learner (with `overrides` of its options) as it updates in LP3: its
  mirror loss at LP3's ω_s."""
  agent = loop.build_agent(options.RunOptions(**overrides))
  agent.symmetry_loss_weight = curriculum.PAPER.phases[-1].weights.omega_s
  return agent


def crossq_agent():
  """`recipe_agent` with CrossQ's critics past their warm-up: renormalising, as they do for
  all but a run's first WARMUP_UPDATES updates."""
  agent = recipe_agent(crossq=True)
  for norm in agent.critic.norms:
    norm.passes.fill_(crossq.WARMUP_UPDATES)
  return agent


def interleaved_update_ms(rounds, updates, threads):
  """{learner: [ms an update, one per round]} of the paper's SAC and the default recipe's
  learners. Each round measures every learner once, in turn, so that a slow spell of the
  machine falls on all of them alike. CrossQ's runs in one process (as its screen does), at one
  and at two torch threads; the others with the actor worker at `threads`."""
  if rounds < 1 or updates < 1:
    raise ValueError(f'--rounds and --updates take counts of 1 or more, got {rounds}, {updates}')
  learners = {  # name: (its learner, with the actor worker, torch threads)
      "the paper's SAC, actor worker": (lambda: None, True, threads),
      "the recipe's, actor worker": (recipe_agent, True, threads),
      "the recipe's with --critic_layer_norm, actor worker": (
          lambda: recipe_agent(critic_layer_norm=True), True, threads),
      "the recipe's with --crossq, one process, 1 thread": (crossq_agent, False, 1),
      "the recipe's with --crossq, one process, 2 threads": (crossq_agent, False, 2)}
  times = {name: [] for name in learners}
  try:
    for _ in range(rounds):
      for name, (build, with_worker, learner_threads) in learners.items():
        torch.set_num_threads(learner_threads)
        times[name].append(1e3 / this_agent_rate(updates, with_worker, build()))
  finally:
    torch.set_num_threads(threads)
  return times


def end_to_end_rate(steps, collector, actor_gradients, lp3=False, recipe='paper'):
  """Environment steps/s of `agents.train` (one update per step) with its flags `collector`
  and `actor_gradients` ('inline' or 'process') and `recipe`'s options, from its own log's
  clock; in LP1 (no f_sym), or with `lp3` in LP3 alone (f_sym in the paper's reward, ω_v up
  to 2.5).

  Measured between the first and the last episode that end after learning has started, so
  start-up, the random-action warm-up and compilation of the model are left out.
  """
  warmup = 1000
  with tempfile.TemporaryDirectory() as workdir:
    loop.train(options.RunOptions(**{
        **options.RECIPES[recipe], 'phase_ends': (), 'workdir': workdir,
        'total_steps': warmup + steps,
        'learning_starts': warmup, 'eval_every': 10**9, 'checkpoint_every': 10**9,
        'replay_size': 50_000, 'progress_every': 10**9, 'collector': collector,
        'actor_gradients': actor_gradients, 'without_lp1': lp3, 'without_lp2': lp3,
        'gate': False}))
    with open(os.path.join(workdir, 'log.csv')) as f:
      rows = [r for r in csv.DictReader(f) if int(r['step']) - int(r['episode_length']) > warmup]
  if len(rows) < 2:
    raise ValueError(f'{steps} steps made fewer than two episodes after warm-up; use more')
  first, last = rows[0], rows[-1]
  return (int(last['step']) - int(first['step'])) / (float(last['wall_s']) - float(first['wall_s']))


def evaluation_pauses(workdir):
  """(pauses, wall_s) of a training run in `workdir`: the seconds that each evaluation in
  eval.csv added to log.csv's clock, and the run's wall seconds. A pause is the wall time of
  the episode after the evaluation less that episode's steps at the rate of the
  PAUSE_BASELINE_EPISODES episodes before it. A run resumes at a checkpoint, which comes with
  an evaluation, so a resumed run's start-up counts in that evaluation's pause."""
  for name in ('log.csv', 'eval.csv'):
    if not os.path.isfile(os.path.join(workdir, name)):
      raise ValueError(f'{workdir} has no {name}: pass a training work folder')
  with open(os.path.join(workdir, 'log.csv')) as f:
    rows = [(int(r['step']), float(r['wall_s'])) for r in csv.DictReader(f)]
  with open(os.path.join(workdir, 'eval.csv')) as f:
    evaluated = {int(r['step']) for r in csv.DictReader(f)}
  if not rows:
    raise ValueError(f'{workdir}/log.csv has no episodes')
  pauses = []
  for i in range(PAUSE_BASELINE_EPISODES, len(rows) - 1):
    step, wall = rows[i]
    if step in evaluated:
      before = rows[i - PAUSE_BASELINE_EPISODES]
      rate = (step - before[0]) / (wall - before[1])
      pauses.append(rows[i + 1][1] - wall - (rows[i + 1][0] - step) / rate)
  return pauses, rows[-1][1]


def print_evaluation_pauses(workdir):
  pauses, wall_s = evaluation_pauses(workdir)
  if not pauses:
    raise ValueError(f'{workdir} has no evaluation with {PAUSE_BASELINE_EPISODES} episodes '
                     'before it and one after')
  print(f'{workdir}: {len(pauses)} evaluations paused training for {sum(pauses):.0f} s of '
        f'{wall_s:.0f} s ({sum(pauses) / wall_s:.1%}); median {np.median(pauses):.1f} s, '
        f'longest {max(pauses):.1f} s, last {pauses[-1]:.1f} s')


def main(argv):
  del argv
  values = flags.FLAGS
  if values.run:
    print_evaluation_pauses(values.run)
    return
  torch.set_num_threads(values.threads)
  malloc.keep_freed_memory()  # as agents.train does; for both learners alike
  if values.rounds:
    for name, times in interleaved_update_ms(values.rounds, values.updates,
                                             values.threads).items():
      print(f'{name + ":":52s} {np.median(times):6.2f} ms an update, median of {len(times)} '
            f'({min(times):.2f}–{max(times):.2f})')
    return
  ours = this_agent_rate(values.updates, with_worker=False)
  split = this_agent_rate(values.updates, with_worker=True)
  # The actor worker uses both cores: stable-baselines3 gets them too, at its better count.
  theirs = stable_baselines3_rates(values.updates, (1, 2))
  collector_ms = collector_step_ms(2000)
  sample_ms = replay_sample_ms(2000)
  layouts = {  # name: (--collector, --actor_gradients)
      'all inline': ('inline', 'inline'),
      'collector process': ('process', 'inline'),
      'actor worker': ('inline', 'process'),  # the default
      'both processes': ('process', 'process')}
  rates = {name: end_to_end_rate(values.train_steps, *layout) for name, layout in layouts.items()}
  lp3_rate = end_to_end_rate(values.train_steps, *layouts['actor worker'], lp3=True)
  recipe_updates = this_agent_rate(values.updates, with_worker=True, agent=recipe_agent())
  layer_norm_updates = this_agent_rate(values.updates, with_worker=True,
                                       agent=recipe_agent(critic_layer_norm=True))
  crossq_updates = this_agent_rate(values.updates, with_worker=False, agent=crossq_agent())
  recipe_rate = end_to_end_rate(values.train_steps, *layouts['actor worker'], lp3=True,
                                recipe='default')
  print(f'torch threads: {values.threads}')
  print(f'this SAC, inline:       {ours:8.1f} updates/s ({1e3 / ours:.2f} ms/update)')
  print(f'this SAC, actor worker: {split:8.1f} updates/s ({1e3 / split:.2f} ms/update)')
  if theirs is None:
    print('stable-baselines3 SAC:  not installed (pip install -e ".[bench]")')
  else:
    for threads, rate in theirs.items():
      print(f'stable-baselines3 SAC:  {rate:8.1f} updates/s ({1e3 / rate:.2f} ms/update) with '
            f'{threads} torch thread{"s" if threads > 1 else ""}')
    best = max(theirs.values())
    print(f'ratio this / sb3:       {ours / best:8.2f} inline, {split / best:.2f} with the '
          'actor worker')
  print(f'collector step:         {collector_ms:8.3f} ms (actor actions and f_sym)')
  print(f'replay draw of {BATCH}:     {sample_ms:8.3f} ms (from a full 1M replay)')
  for name, steps in rates.items():
    print(f'end-to-end, {name + ":":18s} {steps:6.1f} steps/s '
          f'(10M steps in {1e7 / steps / 3600:.1f} h)')
  print(f'end-to-end, actor worker in LP3: {lp3_rate:6.1f} steps/s (f_sym on; '
        f'10M steps in {1e7 / lp3_rate / 3600:.1f} h)')
  for name in ('all inline', 'collector process'):
    print(f'ratio actor worker / {name + ":":18s} {rates["actor worker"] / rates[name]:.2f}')
  print(f'default recipe, update: {recipe_updates:8.1f} updates/s ({1e3 / recipe_updates:.2f} '
        'ms/update, actor worker, mirror loss and averaged actor)')
  print(f'  with layer-normed critics: {layer_norm_updates:8.1f} updates/s '
        f'({1e3 / layer_norm_updates:.2f} ms/update)')
  print(f'  with CrossQ\'s critics:      {crossq_updates:8.1f} updates/s '
        f'({1e3 / crossq_updates:.2f} ms/update, one process)')
  print(f'default recipe, LP3:    {recipe_rate:8.1f} steps/s; outside the updates: '
        f'{1 - recipe_rate / recipe_updates:.0%} of the wall time between evaluations')


if __name__ == '__main__':
  define_flags()
  command_line.run(main, 'agents.benchmark', user_errors=(ValueError,))
