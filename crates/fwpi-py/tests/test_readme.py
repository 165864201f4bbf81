"""The README's Python example runs as written."""

import os

import pytest

from conftest import REPO


def test_the_readme_python_example_runs(tmp_path):
    pytest.importorskip("gymnasium")
    text = (REPO / "README.md").read_text()
    section = text[text.index("## From Python"):]
    code = section[section.index("```python\n") + len("```python\n"):]
    code = code[:code.index("```")]
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        exec(compile(code, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)
    assert (tmp_path / "agent.json").is_file()
