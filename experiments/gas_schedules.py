"""GroverMin schedules side by side: growth λ (paper 2, BBHT 6/5, Dürr–Høyer 8/7).

Run: `python experiments/gas_schedules.py [--keys 500] [--quick] [--out DIR]` (the
same as `quantgraph study gas-schedules`, `--keys` being its `--seeds`, writing to
experiments/results by default): a resumable sweep, `gas-schedules.jsonl` (one
line per search), `gas-schedules.json`, `gas-schedules.md` and
`gas-schedules.png`.  Grid and summary: `quantgraph/studies/schedules.py`.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("gas-schedules", __file__, aliases={"--keys": "--seeds"})
