#!/usr/bin/env python3
"""A reference check of a `cellctl record` file with Python's own readers (issue 19).

Reads FILE.mcap with the `mcap` package, CRCs validated, and checks, independently of the Rust
code:
- every message validates against its channel's JSON Schema (the `jsonschema` package);
- the file has the metadata record `dqcell` with `monotonic_to_utc_offset_ns`, and every
  message's log time and publish time minus that offset equal its payload's
  `header.timestamp_ns` exactly (UTC times, monotonic payload stamps);
- the log times are within `--max-age` seconds of now (UTC; not 1970);
- the summary's per-channel message counts equal the messages read.

Not needed by the Rust tests (`tests/e2e/cellctl_tools.rs` checks the same with the `mcap` and
`jsonschema` crates); run it by hand on a recording:

    pip install mcap jsonschema
    cellctl record -o run.mcap --for 5s
    python3 tools/cellctl/check_recording.py run.mcap

Prints one line per channel and exits 0 if everything holds, 1 with the first failures if not.
"""

import argparse
import json
import sys
import time
from collections import Counter

import jsonschema
from mcap.reader import make_reader


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument(
        "--max-age",
        type=float,
        default=None,
        help="fail if a log time is older than this many seconds (default: no age check)",
    )
    args = ap.parse_args()
    failures = []
    with open(args.file, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        if "dqcell" not in meta:
            print(f"{args.file}: no metadata record 'dqcell' (a recording of an older cellctl?)")
            return 1
        offset = int(meta["dqcell"]["monotonic_to_utc_offset_ns"])
        validators = {}
        for cid, channel in summary.channels.items():
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "jsonschema", (channel.topic, schema.encoding)
            s = json.loads(schema.data)
            jsonschema.Draft202012Validator.check_schema(s)
            validators[cid] = jsonschema.Draft202012Validator(s)
        counts = Counter()
        now_ns = time.time_ns()
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            v = json.loads(message.data)
            counts[channel.id] += 1
            errors = list(validators[channel.id].iter_errors(v))
            if errors:
                failures.append(f"{channel.topic} #{message.sequence}: {errors[0].message}")
            stamp = v["header"]["timestamp_ns"]
            if message.log_time - offset != stamp or message.publish_time - offset != stamp:
                failures.append(
                    f"{channel.topic} #{message.sequence}: log {message.log_time} publish "
                    f"{message.publish_time} - offset {offset} != stamp {stamp}"
                )
            if args.max_age is not None and now_ns - message.log_time > args.max_age * 1e9:
                failures.append(f"{channel.topic}: log time {message.log_time} older than --max-age")
            if len(failures) > 20:
                break
        for cid, channel in sorted(summary.channels.items(), key=lambda c: c[1].topic):
            want = summary.statistics.channel_message_counts.get(cid, 0)
            if counts[cid] != want:
                failures.append(f"{channel.topic}: {counts[cid]} messages read, summary says {want}")
            print(f"{channel.topic}: {counts[cid]} messages, schema {summary.schemas[channel.schema_id].name}")
    print(f"offset {offset} ns ({meta['dqcell'].get('clock_source', '?')})")
    if failures:
        print("FAILED:\n  " + "\n  ".join(failures[:20]))
        return 1
    print(f"ok: {sum(counts.values())} messages valid, CRCs checked, times = stamps + offset")
    return 0


if __name__ == "__main__":
    sys.exit(main())
