"""Fig. 13's findings: a trial's outcome in the paper's terms, each condition's verdict, and
the final gate run that a finished ablation trial gets once."""

import json
import os

import pytest

from agents.experiments import gate
from agents.records import atomic
from agents.sweeps import findings, ray_sweep, summary


def episodes(returns, steps_per_episode=1000):
  return [{'step': str((i + 1) * steps_per_episode), 'episode_return': str(r)}
          for i, r in enumerate(returns)]


def evals(falls):
  """eval.csv rows: one evaluation per item of `falls`, a (ω_v = 0, 1, 2.5) triple of falls."""
  return [{'step': str(50_000 * (i + 1)), 'omega_v': str(w), 'fell': str(int(f))}
          for i, triple in enumerate(falls) for w, f in zip((0.0, 1.0, 2.5), triple)]


def test_a_return_that_rises_and_stays_down_collapses_where_it_left_half_its_peak():
  returns = [10.0] * 100 + [1000.0] * 300 + [100.0] * 200
  step = findings.collapse_step(episodes(returns))
  # The 50-episode mean falls below 500 once 28 of its episodes are at 100: episode 428.
  assert step == 428_000
  assert findings.collapse_step(episodes([10.0] * 100 + [1000.0] * 500)) is None
  # A peak in the first tenth is the start, not a rise; a dip that recovers is no collapse.
  assert findings.collapse_step(episodes([1000.0] * 50 + [10.0] * 550)) is None
  assert findings.collapse_step(episodes([10.0] * 100 + [1000.0] * 200 + [100.0] * 100
                                         + [1000.0] * 200)) is None
  assert findings.collapse_step(episodes([5.0] * 60)) is None  # too short to say
  # A fall in the last episodes, shorter than a tenth of the curve, is no collapse yet.
  assert findings.collapse_step(episodes([10.0] * 100 + [1000.0] * 460 + [100.0] * 70)) is None
  assert findings.collapse_step(episodes([-50.0] * 300 + [-500.0] * 300)) is None  # no rise


def test_classes_from_the_final_gaits_and_the_evaluations():
  both = {'passed': True, 'gaits': {'walk': 'walk', 'run': 'run'}}
  walking = {'passed': False, 'gaits': {'walk': 'walk', 'run': 'fell'}}
  running = {'passed': False, 'gaits': {'walk': 'transient', 'run': 'run'}}
  neither = {'passed': False, 'gaits': {'walk': 'fell', 'run': 'fell'}}
  flat = episodes([100.0] * 200)
  steady_once = evals([(1, 1, 1), (0, 1, 1)])
  falls_always = evals([(1, 1, 1), (1, 0, 1)])  # a 10 s run at ω_v = 1 is not the low or high
  assert findings.trial_outcome(both, flat, steady_once, None)['class'] == 'both'
  assert findings.trial_outcome(walking, flat, steady_once, None)['class'] == 'walking only'
  assert findings.trial_outcome(running, flat, steady_once, None)['class'] == 'running only'
  assert findings.trial_outcome(neither, flat, steady_once, None)['class'] == 'neither'
  outcome = findings.trial_outcome(neither, flat, falls_always, None)
  assert outcome['class'] == 'never'
  assert outcome['fall_free'] == {0.0: (0, 2), 1.0: (1, 2), 2.5: (0, 2)}
  collapsed = episodes([10.0] * 100 + [1000.0] * 300 + [100.0] * 200)
  assert findings.trial_outcome(neither, collapsed, steady_once, None)['class'] == 'collapses'
  # A return that fell while a gait stayed is classed by its gaits; the collapse is reported.
  outcome = findings.trial_outcome(running, collapsed, steady_once, None)
  assert outcome['class'] == 'running only' and outcome['collapse_step'] == 428_000


def test_e_is_slower_than_a_only_against_a_pass_of_the_same_seed():
  def outcome(cls, steps):
    return {'class': cls, 'time_to_gate': {'steps': steps} if steps else None}
  a = outcome('both', 900_000)
  assert findings.compare_with_a(outcome('both', 1_200_000), a) == 'slower than A'
  assert findings.compare_with_a(outcome('both', None), a) == 'slower than A'
  assert findings.compare_with_a(outcome('both', 800_000), a) == 'both'
  assert findings.compare_with_a(outcome('both', None), outcome('both', None)) == 'both'
  assert findings.compare_with_a(outcome('never', None), a) == 'never'
  assert findings.compare_with_a(outcome('both', 900_000), a) == 'both'  # as soon is not slower
  assert findings.compare_with_a(outcome('both', 800_000), None) == 'pending A'
  assert findings.compare_with_a(outcome('never', None), None) == 'never'


def test_a_verdict_counts_the_seeds_that_match_the_paper():
  assert findings.verdict('C', ['walking only'] * 3) == ('reproduced', '3 walking only')
  assert findings.verdict('D', ['both', 'running only', 'both']) == (
      'mixed', '2 both, 1 running only')
  assert findings.verdict('B', ['both'] * 3) == ('not reproduced', '3 both')
  with pytest.raises(ValueError, match="no trial classes of condition 'A'"):
    findings.verdict('A', [])


def test_the_tables_list_every_trial_and_a_verdict_per_condition():
  table = {f'{c}-seed{s}': {'seed': s} for c in 'AEF' for s in (0, 1)}
  gaits = {'walk': 'walk', 'run': 'run'}
  fall_free = {0.0: (3, 4), 1.0: (4, 4), 2.5: (2, 4)}
  def outcome(cls, steps, passed=True):
    return {'final_gate': passed, 'gaits': gaits, 'fall_free': fall_free, 'collapse_step': None,
            'class': cls, 'time_to_gate': {'steps': steps} if steps else None}
  outcomes = {'A-seed0': outcome('both', 900_000), 'A-seed1': outcome('both', 1_000_000),
              'E-seed0': outcome('both', 1_500_000), 'E-seed1': outcome('both', 700_000),
              'F-seed0': outcome('never', None, False), 'F-seed1': None}
  lines = findings.findings_lines(table, outcomes)
  assert '| E-seed0 | pass | 1,500,000 steps | walk / run | 3 of 4 / 4 of 4 / 2 of 4 | – | ' \
         'slower than A |' in lines
  assert '| E-seed1 | pass | 700,000 steps | walk / run | 3 of 4 / 4 of 4 / 2 of 4 | – | both |' \
         in lines
  assert '| F-seed1 | – | – | – | – | – | final gate not run |' in lines
  # A finished trial's outcome as its result.json gives it back (ω_v keys as strings).
  stored = json.loads(json.dumps(outcomes))
  assert findings.findings_lines(table, stored) == lines
  verdicts = {line.split(' | ')[0][2:]: line.split(' | ')[3] for line in lines
              if line.startswith('| ') and line.count(' | ') == 4}
  assert verdicts == {'condition': 'verdict', 'A': 'reproduced', 'E': 'mixed',
                      'F': 'not yet (1 of 2 seeds)'}
  assert lines[-1].endswith('| not yet (1 of 2 seeds) | final gaits walk / run; steps to the '
                            'gate none; no fall at ω_v = 0 / 2.5 in 3 of 4 / 2 of 4 evaluations; '
                            'no collapse |')
  waiting = findings.findings_lines(table, {**outcomes, 'A-seed1': None})
  assert '| E-seed1 | pass | 700,000 steps | walk / run | 3 of 4 / 4 of 4 / 2 of 4 | – | ' \
         'pending A |' in waiting
  assert any(line.startswith('| E |') and line.endswith(
      "| not yet (1 of 2 seeds) | final gaits walk / run ×2; steps to the gate 1,500,000 (A's "
      "900,000), 700,000 (A's –); no fall at ω_v = 0 / 2.5 in 6 of 8 / 4 of 8 evaluations; "
      "no collapse |") for line in waiting)
  assert findings.applies({'A', 'B', 'F'}) and not findings.applies({'recipe', 'lr_1e-3'})
  assert not findings.applies({'B', 'C'})


def test_the_measured_reason_pools_the_seeds_and_sets_e_beside_a():
  def outcome(walk, run, steps, fall_free, collapse=None):
    return {'gaits': {'walk': walk, 'run': run}, 'fall_free': fall_free,
            'collapse_step': collapse, 'time_to_gate': {'steps': steps} if steps else None}
  outcomes = [outcome('walk', 'run', 1_200_000, {0.0: (50, 60), 1.0: (60, 60), 2.5: (40, 60)}),
              outcome('walk', 'run', None, {0.0: (60, 60), 1.0: (60, 60), 2.5: (0, 60)},
                      collapse=2_100_000),
              outcome('walk', 'fell', 800_000, {0.0: (10, 60), 1.0: (0, 60), 2.5: (5, 60)})]
  assert findings.measured(outcomes) == (
      'final gaits walk / run ×2, walk / fell; steps to the gate 1,200,000, none, 800,000; '
      'no fall at ω_v = 0 / 2.5 in 120 of 180 / 45 of 180 evaluations; '
      'the return collapses at 2,100,000')
  a_outcomes = [outcome('walk', 'run', 900_000, {}), None, outcome('walk', 'run', None, {})]
  stored = json.loads(json.dumps(outcomes))  # as result.json gives them back
  assert findings.measured(stored, a_outcomes).startswith(
      "final gaits walk / run ×2, walk / fell; steps to the gate 1,200,000 (A's 900,000), "
      "none (A's –), 800,000 (A's none); no fall at ω_v = 0 / 2.5 in 120 of 180 / 45 of 180")


def test_the_final_gate_writes_the_gaits_of_its_default_start(tmp_path, monkeypatch):
  with pytest.raises(FileNotFoundError, match='no policy.safetensors'):
    findings.run_final_gate(str(tmp_path))
  assert not os.path.exists(tmp_path / findings.FINAL_GATE)
  (tmp_path / 'policy.safetensors').write_bytes(b'')
  rows = [{'check': 'walk', 'start': 'default', 'fell': False, 'gait': 'walk'},
          {'check': 'run', 'start': 'default', 'fell': True, 'gait': 'run'},
          {'check': 'walk', 'start': 'trained', 'fell': False, 'gait': 'transient'},
          {'check': 'sweep', 'start': 'default', 'fell': False, 'gait': 'walk'}]
  checks = [gate.Check('walk', 'default', True, 'ok'), gate.Check('run', 'default', False, 'fell')]
  monkeypatch.setattr(gate, 'evaluate_rows', lambda path, workers: (checks, False, rows))
  written = findings.run_final_gate(str(tmp_path))
  with open(tmp_path / findings.FINAL_GATE) as f:
    assert json.load(f) == written
  assert written['gaits'] == {'walk': 'walk', 'run': 'fell'} and not written['passed']
  assert written['checks'][1] == {'name': 'run', 'start': 'default', 'passed': False,
                                  'detail': 'fell'}


def test_a_finished_trial_gets_its_final_gate_once_and_its_outcome_in_result_json(
    tmp_path, monkeypatch):
  atomic.write_json(str(tmp_path / summary.RESULT), {'steps': 5})  # finished before the gate
  (tmp_path / 'log.csv').write_text('step,episode_return,wall_s\n1000,5.0,1.0\n')
  (tmp_path / 'eval.csv').write_text('step,omega_v,fell,distance,gate\n1000,0.0,1,0.5,\n')
  calls = []
  def fake_gate(workdir, workers):
    calls.append(workers)
    atomic.write_json(os.path.join(workdir, findings.FINAL_GATE),
                      {'passed': False, 'gaits': {'walk': 'fell', 'run': 'fell'}})
  monkeypatch.setattr(findings, 'run_final_gate', fake_gate)
  result = ray_sweep.run_trial(str(tmp_path), {'seed': 0}, final_gate=True, workers=2)
  assert calls == [2] and result['outcome']['class'] == 'never'
  with open(tmp_path / summary.RESULT) as f:
    assert json.load(f)['outcome']['class'] == 'never'
  again = ray_sweep.run_trial(str(tmp_path), {'seed': 0}, final_gate=True)
  assert again['outcome']['class'] == 'never' and calls == [2]  # read back, not run again


def test_a_final_gate_that_fails_is_a_failed_trial_for_ray_to_retry(tmp_path, monkeypatch):
  atomic.write_json(str(tmp_path / summary.RESULT), {'steps': 5})
  def broken_gate(workdir, workers):
    raise ValueError('no policy here')
  monkeypatch.setattr(findings, 'run_final_gate', broken_gate)
  with pytest.raises(ray_sweep.TrialFailed, match='its final gate failed: no policy here'):
    ray_sweep.run_trial(str(tmp_path), {'seed': 0}, final_gate=True)
  assert not os.path.exists(tmp_path / findings.FINAL_GATE)
