"""How long the lab's Python tracking server takes to relay a step, at a few rates (docs/habitat.md).

A diagnostic, not part of the CLI: it starts ``hexplan habitat lab tracking`` on a free loopback port,
sends ``send_step`` at each rate for a few seconds with the sending time as the time stamp, and prints
how many steps a subscriber got back and the relay's p50/p99/max in milliseconds.

    python docs/scripts/habitat_relay_lag.py --rates 180,360,720 --seconds 3
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

from hexplan.stats import percentile
from hexplan_plugins.habitat._wire import Connection, wait_for_port
from hexplan_plugins.habitat.bench import free_ports


def measure(port: int, rate: float, seconds: float) -> dict:
    lags: list[float] = []
    sub = Connection.connect("127.0.0.1", port, 1.0,
                             on_message=lambda m: lags.append(time.perf_counter() - json.loads(m.body)["time_stamp"]))
    sub.request("!subscribe", timeout=2.0)
    pub = Connection.connect("127.0.0.1", port, 1.0)
    n = int(rate * seconds)
    t0 = time.perf_counter()
    for i in range(n):
        pause = t0 + i / rate - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        pub.post("send_step", json.dumps({"time_stamp": time.perf_counter(), "agent_name": "prey", "frame": i,
                                          "location": {"x": 0.5, "y": 0.5}, "rotation": 0.0, "data": ""}))
    time.sleep(1.0)
    sub.close()
    pub.close()
    ms = [x * 1000.0 for x in lags]
    return {"rate": rate, "sent": n, "relayed": len(ms), "p50_ms": percentile(ms, 50), "p99_ms": percentile(ms, 99),
            "max_ms": max(ms) if ms else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rates", default="180,360,720", help="steps per second, comma-separated")
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    port = free_ports(1)[0]
    server = subprocess.Popen([sys.executable, "-P", "-m", "hexplan", "habitat", "lab", "tracking", "--port", str(port)],
                              stderr=subprocess.DEVNULL)
    try:
        if not wait_for_port("127.0.0.1", port, 60.0):
            sys.exit("the lab's tracking server did not start")
        time.sleep(0.5)
        for rate in (float(r) for r in args.rates.split(",")):
            print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in measure(port, rate, args.seconds).items()}))
    finally:
        server.terminate()
        server.wait(timeout=10)


if __name__ == "__main__":
    main()
