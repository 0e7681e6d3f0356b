"""The README's Python examples run, and the lines that say what they give (``# True``) give it."""

import re
from pathlib import Path

README = Path(__file__).parent.parent / "README.md"


def _blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_has_a_quick_start():
    assert any("ilc.ILCLoop" in b for b in _blocks())


def test_readme_examples_run_and_say_the_truth():
    for block in _blocks():
        env: dict = {}
        for line in block.splitlines():
            code, _, comment = line.partition("#")
            word = comment.strip().split(":")[0].split()[0] if comment.strip() else ""
            if word in ("True", "False") and code.strip():
                assert bool(eval(code, env)) is (word == "True"), line
            else:
                exec(line, env)
