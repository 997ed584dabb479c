#!/usr/bin/env python3
"""Reads a run folder's run.mcap with Python's `mcap` package (an MCAP reader independent of
the Rust writer) and checks every channel: its topic, schema name and encoding, message
encoding, and message count (the ticks of summary.json for the per-tick channels, the rows of
events.csv for /vigil/events), that the messages are JSON in time order, and that the summary
section agrees. Exit code 0 when every check passes.

    python3 tools/foxglove/check_mcap.py runs/fig3-1
"""

import csv
import json
import sys
from collections import Counter
from pathlib import Path

from mcap.reader import make_reader

# topic -> (schema name, one message per tick); README.md, "run.mcap".
CHANNELS = {
    "/vigil/scene": ("foxglove.SceneUpdate", True),
    "/vigil/zones": ("foxglove.SceneUpdate", True),
    "/vigil/tick": ("vigil.Tick", True),
    "/vigil/events": ("foxglove.Log", False),
}


def main(folder: Path) -> int:
    summary = json.loads((folder / "summary.json").read_text())
    ticks = summary["ticks"]
    with open(folder / "events.csv", newline="") as f:
        events = sum(1 for _ in csv.DictReader(f))
    failures = []
    counts = Counter()
    last = -1
    with open(folder / "run.mcap", "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            want = CHANNELS.get(channel.topic)
            if want is None:
                failures.append(f"unknown topic {channel.topic}")
                continue
            got = (schema.name, schema.encoding, channel.message_encoding)
            if got != (want[0], "jsonschema", "json"):
                failures.append(f"{channel.topic}: schema {got}")
            json.loads(message.data)
            if message.log_time < last:
                failures.append(f"{channel.topic}: a message out of time order")
            last = message.log_time
            counts[channel.topic] += 1
        stats = reader.get_summary().statistics
    for topic, (_, per_tick) in CHANNELS.items():
        want = ticks if per_tick else events
        if counts[topic] != want:
            failures.append(f"{topic}: {counts[topic]} messages, want {want}")
    if stats.message_count != sum(counts.values()):
        failures.append(f"summary: {stats.message_count} messages, read {sum(counts.values())}")
    for line in failures[:20]:
        print("FAIL", line)
    total = sum(counts.values())
    verdict = f"{len(failures)} failures" if failures else "ok"
    print(f"run.mcap: {len(CHANNELS)} channels, {total} messages over {ticks} ticks: {verdict}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
