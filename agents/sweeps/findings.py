"""Fig. 13's findings (§3.6): each ablation trial's outcome in the paper's terms, and each
condition's verdict against what the paper found.

A trial's outcome comes from its own files: `eval.csv` (the 10 s episodes at ω_v = 0, 1 and
2.5 over training), `log.csv` (the episode returns), `best.json` (the gate pass) and
`final_gate.json`, one full gate run on the final `policy.safetensors` (`run_final_gate`),
whose walk and run trials give the gait at the low and the high command. Its class:

- by the final gaits: `both` (walks at ω_v = 0 and runs at 2.5), `walking only` or
  `running only`;
- with neither gait: `collapses` if the return rose and then fell for good (`collapse_step`),
  else `never` if no evaluation at ω_v = 0 or 2.5 ever went its 10 s without a fall, else
  `neither`;
- E's trials compare with A's of the same seed: `slower than A` where both gaits are found and
  A's seed passed the gate in fewer steps (or E's did not pass); `pending A` until A's trial
  has its outcome.

A condition is `not yet` until every seed has its outcome; then `reproduced` where every
seed's class is the paper's, `not reproduced` where none is, and `mixed` between. Beside the
verdict, what was measured of its finished seeds gives the reason (`measured`).
"""

import dataclasses
import os

import numpy as np

from agents.experiments import gate
from agents.records import atomic
from agents.training.loop import EVAL_COMMANDS
from biped_suite import suite

FINAL_GATE = 'final_gate.json'  # a trial's full gate run on its final policy
COLLAPSE_FRACTION = 0.5         # a return below this share of its peak, to the end, has collapsed
RISE_FRACTION = 0.1             # the peak is after this share of the return's curve, and the
                                # collapse lasts at least this share of it
COLLAPSE_WINDOW = 50            # episodes averaged for the return's curve
GAIT_COMMANDS = {'walk': suite.WALK_COMMAND, 'run': suite.RUN_COMMAND}  # low and high ω_v
# Each condition's finding in the paper: (class, the paper's words).
PAPER = {
    'A': ('both', 'walks, runs and switches gait'),
    'B': ('collapses', 'learns, then collapses: steady at small ω_v by 6M steps, unstable '
                       'around 7M, falling at once after 8M'),
    'C': ('walking only', 'walks only; falls after a few steps at large ω_v'),
    'D': ('running only', 'runs only; no walking gait, falls at small ω_v'),
    'E': ('slower than A', 'learns both, in more steps than A'),
    'F': ('never', 'never finds steady locomotion; falls from the start'),
}


def run_final_gate(workdir, workers=2):
  """The full gate on `workdir`'s final policy.safetensors, into `workdir/final_gate.json`:
  whether it passes, its checks, and the gait of its walk and run trials from the default
  start (`fell` where the trial fell). Returns what it wrote."""
  path = os.path.join(workdir, 'policy.safetensors')
  if not os.path.exists(path):
    raise FileNotFoundError(f'{workdir} has no policy.safetensors: has the trial run?')
  checks, passed, rows = gate.evaluate_rows(path, workers)
  gaits = {r['check']: 'fell' if r['fell'] else r['gait'] for r in rows
           if r['check'] in GAIT_COMMANDS and r['start'] == 'default'}
  result = {'passed': passed, 'gaits': gaits, 'checks': [dataclasses.asdict(c) for c in checks]}
  atomic.write_json(os.path.join(workdir, FINAL_GATE), result)
  return result


def collapse_step(episodes):
  """The step from which the return's curve (the running mean over COLLAPSE_WINDOW episodes of
  `episodes`, log.csv's rows) stays below COLLAPSE_FRACTION of its positive peak to the run's
  end, where the peak came after the curve's first RISE_FRACTION and the fall lasts at least
  RISE_FRACTION of the curve; else None."""
  if len(episodes) < 2 * COLLAPSE_WINDOW:
    return None
  returns = np.array([float(r['episode_return']) for r in episodes])
  steps = np.array([int(r['step']) for r in episodes])
  curve = np.convolve(returns, np.ones(COLLAPSE_WINDOW) / COLLAPSE_WINDOW, mode='valid')
  steps = steps[COLLAPSE_WINDOW - 1:]
  peak = int(np.argmax(curve))
  if curve[peak] <= 0 or peak < RISE_FRACTION * len(curve):
    return None
  last_above = np.nonzero(curve >= COLLAPSE_FRACTION * curve[peak])[0][-1]
  if len(curve) - 1 - last_above < RISE_FRACTION * len(curve):
    return None
  return int(steps[last_above + 1])


def fall_free(evals):
  """{ω_v: (evaluations without a fall, evaluations)} of eval.csv's rows."""
  counts = {}
  for r in evals:
    done, total = counts.get(float(r['omega_v']), (0, 0))
    counts[float(r['omega_v'])] = (done + (r['fell'] == '0'), total + 1)
  return counts


def gait_class(gaits):
  """both, walking only, running only or neither, from the final gate's `gaits`."""
  walks, runs = gaits.get('walk') == 'walk', gaits.get('run') == 'run'
  return {(True, True): 'both', (True, False): 'walking only', (False, True): 'running only',
          (False, False): 'neither'}[walks, runs]


def trial_outcome(final, episodes, evals, time_to_gate):
  """One trial's outcome in the paper's terms, from its `final` gate (final_gate.json), its
  `episodes` (log.csv's rows), `evals` (eval.csv's) and `time_to_gate` (best.json's, or None)."""
  counts = fall_free(evals)
  collapse = collapse_step(episodes)
  classes = gait_class(final['gaits'])
  steady = any(counts.get(w, (0, 0))[0] for w in GAIT_COMMANDS.values())
  if classes != 'neither':
    finding = classes
  elif collapse is not None:
    finding = 'collapses'
  else:
    finding = 'neither' if steady else 'never'
  return {'final_gate': final['passed'], 'gaits': final['gaits'], 'fall_free': counts,
          'collapse_step': collapse, 'class': finding, 'time_to_gate': time_to_gate}


def compare_with_a(outcome, a_outcome):
  """E's class for one seed: `slower than A` where it finds both gaits and A's trial of the
  same seed (`a_outcome`, None until it has one) passed the gate in fewer steps, or passed
  where this one did not; `pending A` while A's has no outcome."""
  if outcome['class'] != 'both':
    return outcome['class']
  if a_outcome is None:
    return 'pending A'
  if not a_outcome['time_to_gate']:
    return outcome['class']
  a_steps = a_outcome['time_to_gate']['steps']
  mine = outcome['time_to_gate']
  return 'slower than A' if mine is None or mine['steps'] > a_steps else 'both'


def verdict(condition, classes):
  """(reproduced / not reproduced / mixed, the counts) of a condition's trial `classes`, one
  per seed."""
  if not classes:
    raise ValueError(f'no trial classes of condition {condition!r} to judge')
  expected = PAPER[condition][0]
  matching = sum(c == expected for c in classes)
  counts = ', '.join(f'{classes.count(c)} {c}' for c in dict.fromkeys(classes))
  if matching == len(classes):
    return 'reproduced', counts
  return ('not reproduced' if matching == 0 else 'mixed'), counts


def gaits_text(outcome):
  """An outcome's final gaits as 'walk gait / run gait'."""
  return f'{outcome["gaits"].get("walk", "–")} / {outcome["gaits"].get("run", "–")}'


def fall_free_of(outcome):
  """An outcome's fall-free counts keyed by float ω_v: a finished trial's outcome comes back
  from result.json with the keys as strings."""
  return {float(w): counts for w, counts in outcome['fall_free'].items()}


def measured(outcomes, a_outcomes=None):
  """The measured reason for a condition's classes, from its finished seeds' `outcomes`: the
  final gaits at ω_v = 0 / 2.5, the gate passes (each beside A's of the same seed where
  `a_outcomes` gives them, for E), the evaluations without a fall at ω_v = 0 and 2.5 over the
  seeds, and any collapse of the return."""
  gaits = [gaits_text(o) for o in outcomes]
  gait_text = ', '.join(g if gaits.count(g) == 1 else f'{g} ×{gaits.count(g)}'
                        for g in dict.fromkeys(gaits))
  def gate_text(o):  # '–': A's trial of that seed has no outcome yet
    if o is None:
      return '–'
    return f'{o["time_to_gate"]["steps"]:,}' if o['time_to_gate'] else 'none'
  passes = [gate_text(o) for o in outcomes]
  if a_outcomes is not None:
    passes = [f"{p} (A's {gate_text(a)})" for p, a in zip(passes, a_outcomes)]
  counts = [fall_free_of(o) for o in outcomes]
  fall_free_text = ' / '.join(
      '{} of {}'.format(*np.sum([c.get(w, (0, 0)) for c in counts], axis=0, dtype=int))
      for w in GAIT_COMMANDS.values())
  collapses = [f'{o["collapse_step"]:,}' for o in outcomes if o['collapse_step'] is not None]
  return (f'final gaits {gait_text}; steps to the gate {", ".join(passes)}; '
          f'no fall at ω_v = {" / ".join(f"{w:g}" for w in GAIT_COMMANDS.values())} in '
          f'{fall_free_text} evaluations; '
          + (f'the return collapses at {", ".join(collapses)}' if collapses else 'no collapse'))


def condition_of(trial_name):
  """The condition of a sweep's trial `<condition>-seed<k>`."""
  return trial_name.rsplit('-seed', 1)[0]


def applies(conditions):
  """Whether a sweep's `conditions` are Fig. 13's, the ones this module reads."""
  return set(conditions) <= set(PAPER) and 'A' in conditions


def findings_lines(table, outcomes):
  """The Markdown tables of the trials in the paper's terms and of each condition's verdict,
  from the sweep's `table` ({trial name: flags}) and its trials' `outcomes` ({trial name:
  `trial_outcome` or None})."""
  seeds = {name: trial_flags['seed'] for name, trial_flags in table.items()}
  a_of_seed = {seeds[n]: outcomes[n] for n in table if condition_of(n) == 'A'}
  trial_lines = ['| trial | final gate | time to gate | gait at ω_v = 0 / 2.5 (final) | '
                 'evaluations without a fall at ω_v = '
                 + ' / '.join(f'{w:g}' for w in EVAL_COMMANDS) + ' | return collapses at | '
                 'class |', '|---' * 7 + '|']
  by_condition = {}
  for name in table:
    condition, outcome = condition_of(name), outcomes[name]
    if outcome is None:
      trial_lines.append(f'| {name} | – | – | – | – | – | final gate not run |')
      continue
    finding = outcome['class']
    if condition == 'E':
      finding = compare_with_a(outcome, a_of_seed.get(seeds[name]))
    by_condition.setdefault(condition, []).append(finding)
    gate_steps, collapse = outcome['time_to_gate'], outcome['collapse_step']
    by_omega_v = fall_free_of(outcome)
    fall_free_text = ' / '.join('{} of {}'.format(*by_omega_v[w]) if w in by_omega_v else '–'
                                for w in EVAL_COMMANDS)
    cells = [name, 'pass' if outcome['final_gate'] else 'fail',
             f'{gate_steps["steps"]:,} steps' if gate_steps else '–',
             gaits_text(outcome),
             fall_free_text, f'{collapse:,}' if collapse is not None else '–', finding]
    trial_lines.append('| ' + ' | '.join(cells) + ' |')
  condition_lines = ['| condition | the paper | ours | verdict | measured |',
                     '|---|---|---|---|---|']
  for condition in dict.fromkeys(condition_of(n) for n in table):
    expected, words = PAPER[condition]
    names = [n for n in table if condition_of(n) == condition and outcomes[n] is not None]
    a_outcomes = [a_of_seed.get(seeds[n]) for n in names] if condition == 'E' else None
    reason = measured([outcomes[n] for n in names], a_outcomes) if names else '–'
    classes = by_condition.get(condition, [])
    seeds_of_condition = sum(condition_of(n) == condition for n in table)
    if len(classes) < seeds_of_condition or 'pending A' in classes:
      done = len(classes) - classes.count('pending A')
      condition_lines.append(f'| {condition} | {expected}: {words} | – | '
                             f'not yet ({done} of {seeds_of_condition} seeds) | {reason} |')
      continue
    result, counts = verdict(condition, classes)
    condition_lines.append(f'| {condition} | {expected}: {words} | {counts} | {result} | '
                           f'{reason} |')
  return (['## The trials in the paper\'s terms', ''] + trial_lines
          + ['', '## The findings against the paper\'s', ''] + condition_lines)
