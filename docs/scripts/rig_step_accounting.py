"""Do the agent and the rig agree on every episode's step count? Prints the counts and the mismatches.

    python docs/scripts/rig_step_accounting.py [EPISODES] [TIME_SCALE]

Runs ``hexplan rig arenas/open.yaml`` and ``hexplan run ... --transport zenoh`` (TLPPO, 100 branches,
seed 7) on a clean loopback link and compares the rig's "after N steps" lines with the ``steps`` of
the agent's end records. See docs/rig.md.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from hexplan_plugins.transports._rig_process import RigProcess

ARENA = Path(__file__).resolve().parents[2] / "arenas" / "open.yaml"


def main() -> None:
    episodes = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    scale = sys.argv[2] if len(sys.argv) > 2 else "10"
    log = Path(tempfile.mkdtemp()) / "run.jsonl"
    rig = RigProcess(ARENA, "--time-scale", scale, start_timeout=60)
    try:
        done = subprocess.run([sys.executable, "-m", "hexplan", "run", str(ARENA), "--planner", "tlppo", "--budget", "100",
                               "--episodes", str(episodes), "--seed", "7", "--transport", "zenoh", "--connect", rig.endpoint,
                               "--json", "--quiet", "--log", str(log)], capture_output=True, text=True, timeout=3600)
    finally:
        rig.stop()
    ends = [json.loads(line) for line in log.read_text().splitlines() if '"type":"end"' in line]
    rig_steps = [int(re.search(r"after (\d+) steps", line).group(1)) for line in rig.lines if line.startswith("episode ")]
    agent_steps = [e["steps"] for e in ends]
    mismatched = sum(a != r for a, r in zip(agent_steps, rig_steps)) + abs(len(agent_steps) - len(rig_steps))
    interrupted = sum(e["outcome"] == "interrupted" for e in ends)
    print(f"exit status {done.returncode}; episodes {len(ends)}; interrupted {interrupted}; "
          f"step counts that differ from the rig's: {mismatched} of {len(ends)}")


if __name__ == "__main__":
    main()
