"""The README's Python examples run as written, in order, in one namespace (in a scratch
folder: they save a run), and print what they say."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_has_the_api_examples():
    code = "\n".join(_python_blocks())
    assert code, "the README shows no Python example"
    for needle in ("controllers.by_name(", "operating_point(", "hc.linearize(", "load_run(",
                   "run_sweep(", "attracted(res)", "export_csv("):
        assert needle in code, needle


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "readme"}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        for i, block in enumerate(_python_blocks()):
            exec(compile(block, f"README.md python block {i + 1}", "exec"), ns)
    text = out.getvalue()
    assert re.search(r"pole placement, limited servos: diverged at 0\.2\d\d s", text), text
    assert re.search(r"attracted for z0 in \[-?[\d.]+, [\d.]+\] m \(grid step 0\.05 m", text), text
