"""The README, run as written: every shell and Python block, in order, in one fresh folder.

A newcomer types the README's commands top to bottom; each block must run as printed
(commands that needed a file only a later section made, an option the verb requires, a
Python name never defined: each was found that way). The blocks run here exactly as the
README writes them, with three kinds of exception, each listed in this file with its
reason and each checked to still match the README (a bound that matches nothing fails):

- the set-up section (the install commands: CI runs the test command itself, and the main
  command is the full reproduction test, ``test_reproduce.py``, marked ``full``);
- bounds on work: fewer epochs, seeds and episodes, where the README's numbers only make a
  run longer (``BOUNDS``);
- the user's own robot, which the README asks the user to bring: a URDF and two logs of
  the robot running the excitation, made here as ``examples/own_robot.py`` makes them
  (``_bring_own_robot``) before the block that first names ``arm.urdf``;
- the repository's folder, where the README's commands that name ``tests/data`` run: its
  ``tests/data`` is copied into the fresh folder.

Slow (minutes): CI runs it with the other slow tests.
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

#: (pattern in a command or Python block, replacement, why): bounds on work only.
BOUNDS: list[tuple[str, str, str]] = [
    (r"--epochs \d+", "--epochs 3", "fewer LM epochs: the command runs the same way"),
    (r"--episodes 60\b", "--episodes 12", "fewer episodes to simulate and train on"),
    (r"--val-episodes 52:", "--val-episodes 10:", "with 12 episodes, the last two validate"),
    (r"--seeds \d+", "--seeds 1 --no-beyond", "the reproduction itself is test_reproduce's full run"),
    (r"rd\.NIIM\(seed=0\)", "rd.NIIM(seed=0, epochs=5)", "fewer LM epochs"),
    (r"rd\.Lagrangian\(stride=4\)", "rd.Lagrangian(stride=4, epochs=2)", "fewer LM epochs"),
]


@dataclass(frozen=True)
class Block:
    """One fenced block of the README: its language, its text and its first line number."""

    language: str
    text: str
    line: int


def readme_blocks(text: str) -> list[Block]:
    """Fenced blocks after the set-up section, in order."""
    blocks, inside, language, start, lines = [], False, "", 0, []
    setup_done = False
    for number, line in enumerate(text.splitlines(), 1):
        if line.startswith("## ") and not line.startswith("## Set up"):
            setup_done = True
        if line.startswith("```"):
            if inside:
                if setup_done:
                    blocks.append(Block(language, "\n".join(lines), start))
                inside, lines = False, []
            else:
                inside, language, start = True, line[3:].strip(), number
            continue
        if inside:
            lines.append(line)
    return blocks


def shell_commands(block: Block) -> list[str]:
    """The commands of a shell block: continuation lines joined, comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", block.text)
    return [line.strip() for line in joined.splitlines() if line.strip() and not line.strip().startswith("#")]


def is_code(block: Block) -> bool:
    """Python blocks, and shell blocks of robodyn commands (not the flow diagram)."""
    if block.language == "python":
        return True
    return any(c.startswith("robodyn ") for c in shell_commands(block))


def bounded(text: str, used: set[str]) -> str:
    for pattern, replacement, _why in BOUNDS:
        text, count = re.subn(pattern, replacement, text)
        if count:
            used.add(pattern)
    return text


def _bring_own_robot(folder: Path) -> None:
    """What the README asks the user to bring: a URDF and logs of the robot running."""
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import own_robot
    finally:
        sys.path.remove(str(ROOT / "examples"))
    own_robot.write_urdf(folder / "arm.urdf")
    plant = ["--robot", str(folder / "arm.urdf"), *own_robot.PLANT, "--controller", "smc-sat", "--duration", "10"]
    for seed, log in ((0, "run.csv"), (1, "held_out.csv")):
        traj, run = folder / f"_traj{seed}.json", folder / f"_run{seed}.npz"
        _robodyn(folder, ["excite", "--robot", str(folder / "arm.urdf"), "--seed", str(seed), "--harmonics", "3",
                          "--starts", "2", "--out", str(traj)])
        _robodyn(folder, ["simulate", *plant, "--trajectory", str(traj), "--out", str(run)])
        own_robot.write_log(run, folder / log, seed)


def _robodyn(folder: Path, argv: list[str], shown: str = "") -> None:
    # a generous hang guard only (a loaded 2-core machine): the work is bounded by BOUNDS
    done = subprocess.run([sys.executable, "-m", "robodyn", *argv], cwd=folder, capture_output=True,
                          text=True, timeout=1800)
    assert done.returncode == 0, f"README command failed ({done.returncode}): {shown or argv}\n{done.stderr}"


def test_readme_blocks_are_found_and_bounds_match_them():
    blocks = [b for b in readme_blocks(README.read_text(encoding="utf-8")) if is_code(b)]
    assert sum(b.language == "python" for b in blocks) >= 1 and sum(b.language != "python" for b in blocks) >= 3
    commands = [c for b in blocks if b.language != "python" for c in shell_commands(b)]
    strange = [c for c in commands if not c.startswith("robodyn ")]
    assert not strange, f"shell lines the README test cannot run as robodyn commands: {strange}"


@pytest.mark.slow
def test_every_readme_block_runs_as_written(tmp_path):
    blocks = [b for b in readme_blocks(README.read_text(encoding="utf-8")) if is_code(b)]
    used: set[str] = set()
    own_robot_ready = False
    namespace: dict = {"__name__": "__readme__"}
    shutil.copytree(ROOT / "tests" / "data", tmp_path / "tests" / "data")
    for block in blocks:
        if "arm.urdf" in block.text and not own_robot_ready:
            _bring_own_robot(tmp_path)
            own_robot_ready = True
        if block.language == "python":
            code = bounded(block.text, used)
            with pytest.MonkeyPatch.context() as mp:
                mp.chdir(tmp_path)
                try:
                    exec(compile(code, f"README.md:{block.line}", "exec"), namespace)
                except Exception as exc:  # the block's line and the error, as a reader needs them
                    pytest.fail(f"README Python block at line {block.line} fails: {type(exc).__name__}: {exc}")
            continue
        for command in shell_commands(block):
            argv = shlex.split(bounded(command, used), comments=True)[1:]
            _robodyn(tmp_path, argv, shown=f"README.md:{block.line}: {command}")
    unused = [p for p, _, _ in BOUNDS if p not in used]
    assert not unused, f"bounds that no longer match the README (remove or update them): {unused}"
