import os, sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))  # tests/balance.py


def pytest_addoption(parser):
  parser.addoption('--sweeps', action='store_true',
                   help='also run the tests that run whole sweeps on Ray (about 2 min)')


def pytest_configure(config):
  config.addinivalue_line('markers', 'sweep: runs a whole sweep on Ray; needs --sweeps')


def pytest_collection_modifyitems(config, items):
  """The suite keeps to 10 minutes on 2 cores: a test that runs a sweep is opt-in."""
  if config.getoption('--sweeps'):
    return
  skip = pytest.mark.skip(reason='runs a whole sweep on Ray: pytest --sweeps')
  for item in items:
    if item.get_closest_marker('sweep'):
      item.add_marker(skip)
