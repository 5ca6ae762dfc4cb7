"""Every Python sample in the README and docs/ runs as written (the blocks of one page run in
order, in one namespace, from the repository root)."""
import os
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# Pages whose samples take over half a minute here (gradients through the simulator, eager env
# steps, a trained policy's rollout): they run in CI, with the slow tests.
SLOW_PAGES = {"ablations.md", "agents.md", "api.md"}
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def test_the_docs_have_python_samples():
    assert sum(len(BLOCK.findall(p.read_text())) for p in PAGES) >= 5


@pytest.mark.parametrize("page", [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW_PAGES else p
                                  for p in PAGES], ids=[p.name for p in PAGES])
def test_python_samples_run(page, monkeypatch, tmp_path):
    blocks = BLOCK.findall(page.read_text())
    if not blocks:
        pytest.skip(f"{page.name} has no Python samples")
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("JAXOCC_SUMO_CACHE", os.environ.get("JAXOCC_SUMO_CACHE", str(tmp_path / "sumo")))
    namespace = {"__name__": f"docs_{page.stem}"}
    for i, code in enumerate(blocks):
        try:
            exec(compile(code, f"{page.name} block {i + 1}", "exec"), namespace)
        except Exception as e:
            raise AssertionError(f"{page.name}, Python block {i + 1} fails: {type(e).__name__}: {e}\n{code}") from e
