#!/usr/bin/env python3
"""Reads an MCAP recording with the official Python reader (`pip install mcap`)
and prints a JSON summary on stdout, for the Rust tests to assert on and for
people to look at a recording:

  python3 tests/peers/mcap_check.py FILE.mcap

Fields: size, indexed (a summary section was found and used), recovered (no
usable summary: the file was read linearly and stopped at `error`, as after a
killed recorder), profile/library, channels (topic, schema name and encoding,
message encoding, count, monotonic log times in file order, payload timestamp
equal to the log time, required schema fields missing), summary_counts (the
summary's statistics, if indexed), and samples (the first and last decoded
payload per topic; GeoJSON payloads are reduced to their features'
properties), and log (the text of the first 1000 foxglove.Log messages).
Exit status 0 whenever the file could be opened.
"""

import json
import os
import sys

from mcap.reader import make_reader
from mcap.records import Channel, Header, Message, Schema
from mcap.stream_reader import StreamReader


def linear(f):
    """Every schema, channel and message up to the first unreadable record."""
    schemas, channels, messages, header, error = {}, {}, [], None, None
    try:
        for r in StreamReader(f, skip_magic=False, validate_crcs=True).records:
            if isinstance(r, Header):
                header = r
            elif isinstance(r, Schema):
                schemas[r.id] = r
            elif isinstance(r, Channel):
                channels[r.id] = r
            elif isinstance(r, Message):
                messages.append(r)
    except Exception as e:  # a torn tail: keep what was read
        error = f"{type(e).__name__}: {e}"
    return header, schemas, channels, messages, error


def indexed(f):
    reader = make_reader(f, validate_crcs=True)
    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes:
        raise ValueError("no summary")
    header = reader.get_header()
    messages = [m for _, _, m in reader.iter_messages(log_time_order=False)]
    return header, summary.schemas, summary.channels, messages, summary


def reduce(topic, schema, payload):
    if schema == "foxglove.GeoJSON":
        doc = json.loads(payload["geojson"])
        return {
            "type": doc.get("type"),
            "features": len(doc.get("features", [])),
            "properties": [
                {k: v for k, v in ft.get("properties", {}).items()}
                for ft in doc.get("features", [])
            ],
        }
    return payload


def main(path):
    out = {"file": path, "size": os.path.getsize(path)}
    summary = None
    with open(path, "rb") as f:
        try:
            header, schemas, channels, messages, summary = indexed(f)
            out["indexed"], out["recovered"], out["error"] = True, False, None
        except Exception as e:
            f.seek(0)
            header, schemas, channels, messages, error = linear(f)
            out["indexed"], out["recovered"] = False, True
            out["error"] = error or f"no usable summary ({type(e).__name__}: {e})"
    out["profile"] = header.profile if header else None
    out["library"] = header.library if header else None
    per = {}
    for cid, ch in sorted(channels.items()):
        sc = schemas.get(ch.schema_id)
        required = []
        if sc is not None and sc.encoding == "jsonschema":
            required = json.loads(sc.data).get("required", [])
        per[cid] = {
            "topic": ch.topic,
            "schema": sc.name if sc else None,
            "schema_encoding": sc.encoding if sc else None,
            "message_encoding": ch.message_encoding,
            "count": 0,
            "monotonic": True,
            "timestamps_match": True,
            "missing_fields": 0,
            "first_ns": None,
            "last_ns": None,
            "_required": required,
            "_first": None,
            "_last": None,
        }
    for m in messages:
        c = per.get(m.channel_id)
        if c is None:
            continue
        c["count"] += 1
        if c["last_ns"] is not None and m.log_time < c["last_ns"]:
            c["monotonic"] = False
        if c["first_ns"] is None:
            c["first_ns"] = m.log_time
        c["last_ns"] = m.log_time
        payload = json.loads(m.data)
        c["missing_fields"] += sum(1 for k in c["_required"] if k not in payload)
        ts = payload.get("timestamp")
        if ts is not None and ts["sec"] * 1_000_000_000 + ts["nsec"] != m.log_time:
            c["timestamps_match"] = False
        if c["_first"] is None:
            c["_first"] = payload
        c["_last"] = payload
    log = []
    for m in messages:
        c = per.get(m.channel_id)
        if c is not None and c["schema"] == "foxglove.Log" and len(log) < 1000:
            log.append(json.loads(m.data)["message"])
    samples = {}
    for c in per.values():
        samples[c["topic"]] = {
            "first": reduce(c["topic"], c["schema"], c["_first"]) if c["_first"] else None,
            "last": reduce(c["topic"], c["schema"], c["_last"]) if c["_last"] else None,
        }
        for k in ("_required", "_first", "_last"):
            del c[k]
    out["channels"] = list(per.values())
    out["messages"] = sum(c["count"] for c in per.values())
    if summary is not None and summary.statistics is not None:
        out["summary_counts"] = {
            channels[cid].topic: n
            for cid, n in summary.statistics.channel_message_counts.items()
        }
    out["samples"] = samples
    out["log"] = log
    json.dump(out, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: mcap_check.py FILE.mcap")
    main(sys.argv[1])
