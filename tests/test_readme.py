"""The README's Python examples run as written; the simulation example collides with nothing."""

import re
from pathlib import Path


def test_readme_examples_run():
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    examples = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert len(examples) >= 2
    namespace: dict = {}
    exec(compile(examples[0], "README.md", "exec"), namespace)
    assert not namespace["collisions"]
    assert namespace["magbot"].single_track()
    for example in examples[1:]:
        exec(compile(example, "README.md", "exec"), {})
