"""CSV files of result rows: floats to 6 significant digits, everything else as is."""

import csv
import os


def format_row(row):
  return {k: (f'{v:.6g}' if isinstance(v, float) else v) for k, v in row.items()}


def write(path, rows):
  """Writes the dicts `rows` (columns from the first) to `path`."""
  with open(path, 'w', newline='') as f:
    writer = csv.DictWriter(f, list(rows[0]))
    writer.writeheader()
    writer.writerows(format_row(row) for row in rows)


class Log:
  """An append-only CSV of rows with a `step` column, written a row at a time. On resume
  (`keep_until_step` given), the rows past that step are dropped; else the file starts empty."""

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
      csv.DictWriter(f, self.fields).writerow(format_row(row))
