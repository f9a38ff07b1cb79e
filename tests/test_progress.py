"""robodyn's progress bars start no thread (so a caller may still fork safely)."""

import subprocess
import sys

SCRIPT = """
import threading
from {module} import {name} as bar_factory
bar = bar_factory(total=2, disable=False)
bar.update(2)
print(sorted(t.name for t in threading.enumerate()))
bar.close()
"""


def threads_after_a_bar(module: str, name: str) -> str:
    done = subprocess.run([sys.executable, "-c", SCRIPT.format(module=module, name=name)],
                          capture_output=True, text=True, timeout=600)  # a hang guard: the child runs for ~1 s
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_robodyn_bars_start_no_monitor_thread_where_tqdm_would():
    assert "tqdm_monitor" in threads_after_a_bar("tqdm.auto", "tqdm")  # what is avoided
    assert threads_after_a_bar("robodyn.progress", "progress_bar") == "['MainThread']"
