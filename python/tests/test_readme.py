"""The README's Python example runs as written."""

import pathlib
import re


def test_the_readme_python_example_runs(capsys):
    readme = pathlib.Path(__file__).resolve().parents[2] / "README.md"
    blocks = re.findall(r"```python\n(.*?)```", readme.read_text(), re.S)
    assert blocks, "no Python example in the README"
    code = "\n".join(line[2:] if line.startswith("  ") else line for line in blocks[0].splitlines())
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "engaged" in out or "engaging" in out or "idle" in out
