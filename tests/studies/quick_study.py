"""Run one study in quick mode through the command (``cli.main``, in this process: a study's
compiled programs serve the next study of the file that solves the same shapes), and check the
files it must write."""

import contextlib
import io
import json
import subprocess
import sys

from quantgraph import cli


def run_quick_study(name, out, *extra, fresh_process=False):
    """``fresh_process``: run the command in a process of its own (XLA:CPU's compiler segfaulted, in two of
    three clean runs, compiling the fidelity study in a worker that had compiled the rest of the suite)."""
    argv = ["study", name, "--quick", "--out", str(out), "--json", *extra]
    if fresh_process:
        done = subprocess.run([sys.executable, "-m", "quantgraph.cli", *argv], capture_output=True, text=True)
        code, out_text, err_text = done.returncode, done.stdout, done.stderr
    else:
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = cli.main(argv)
        out_text, err_text = stdout.getvalue(), stderr.getvalue()
    assert code == 0, err_text
    summary = json.loads(out_text)
    stem = out / f"{name}-quick"
    for suffix in (".jsonl", ".json", ".md", ".png"):
        assert (stem.parent / (stem.name + suffix)).stat().st_size > 0
    md = (stem.parent / (stem.name + ".md")).read_text()
    assert summary["conclusion"] in md
    assert summary["note"].startswith("Quick run") and "illustrative only" in md.splitlines()[0]   # issue 30
    return summary


def quick_md(path) -> str:
    """A quick study's table file without its first paragraph, the note that it is illustrative (checked)."""
    note, _, rest = path.read_text().partition("\n\n")
    assert "illustrative only" in note, note
    return rest
