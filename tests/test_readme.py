"""The README stays true: generated tables match the code, and the topic table names every topic."""
import re
import subprocess
import sys

from graph import REPO
from msgs_json import topics


def test_generated_tables_are_up_to_date(spawns):
    out = subprocess.run([sys.executable, str(REPO / "scripts" / "readme_tables"), "--check"], capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr


def test_every_topic_is_in_the_topic_table():
    readme = (REPO / "README.md").read_text()
    for name, value in vars(topics).items():
        if name.isupper() and isinstance(value, str):
            shown = value if value.startswith("/") else f"/robot_<id>/{value}"
            assert f"`{shown}`" in readme, f"topic {shown} ({name}) is missing from the README's topic table"


def test_quick_start_has_exactly_two_commands():
    readme = (REPO / "README.md").read_text()
    block = re.search(r"## Quick start.*?```bash\n(.*?)```", readme, re.S).group(1)
    cmds = [ln for ln in block.splitlines() if ln.strip() and not ln.strip().startswith("#")]
    assert [c.split()[0] for c in cmds] == ["scripts/demo", "scripts/test"], cmds
