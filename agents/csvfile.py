"""CSV files of result rows: floats to 6 significant digits, everything else as is."""

import csv


def format_row(row):
  return {k: (f'{v:.6g}' if isinstance(v, float) else v) for k, v in row.items()}


def write(path, rows):
  """Writes the dicts `rows` (columns from the first) to `path`."""
  with open(path, 'w', newline='') as f:
    writer = csv.DictWriter(f, list(rows[0]))
    writer.writeheader()
    writer.writerows(format_row(row) for row in rows)
