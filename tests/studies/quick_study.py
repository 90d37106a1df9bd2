"""Run one study in quick mode through the command (``cli.main``, in this process: a study's
compiled programs serve the next study of the file that solves the same shapes), and check the
files it must write."""

import contextlib
import io
import json

from quantgraph import cli


def run_quick_study(name, out, *extra):
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = cli.main(["study", name, "--quick", "--out", str(out), "--json", *extra])
    assert code == 0, stderr.getvalue()
    summary = json.loads(stdout.getvalue())
    stem = out / f"{name}-quick"
    for suffix in (".jsonl", ".json", ".md", ".png"):
        assert (stem.parent / (stem.name + suffix)).stat().st_size > 0
    assert summary["conclusion"] in (stem.parent / (stem.name + ".md")).read_text()
    return summary
