"""The env package stays importable without the trainer stack (MARL users on other stacks), and
self-contained: what it cites is in the repository."""

import re
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

from masp.envs.shuttle.config import Quirks


def test_env_package_imports_no_trainer_or_solver_library():
    code = (
        "import sys\n"
        "from masp.envs import shuttle_v0, ShuttleGymEnv\n"
        "env = shuttle_v0.parallel_env(render_mode='rgb_array'); env.reset(seed=0); env.render()\n"
        "heavy = ['torch', 'stable_baselines3', 'imitation', 'ortools', 'supersuit', 'pandas', 'scipy']\n"
        "print(','.join(m for m in heavy if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_masp_points_only_at_documents_in_the_repository():
    """Its docstrings once sent readers to a spec folder outside the repository; they name docs/ now."""
    root = Path(__file__).resolve().parents[1]
    sources = {path: path.read_text() for path in (root / "masp").rglob("*.py")}
    for path, text in sources.items():
        assert "shared/" not in text and "/work" not in text and "spec §" not in text, path
    named = {doc for text in sources.values() for doc in re.findall(r"docs/[\w./-]+\.md", text)}
    assert "docs/published-env.md" in named
    for doc in named:
        assert (root / doc).is_file(), doc
    quirks_doc = (root / "docs" / "published-env.md").read_text()
    for quirk in fields(Quirks):
        assert f"### `{quirk.name}`" in quirks_doc, quirk.name
