#!/usr/bin/python3
"""Decodes an l2f learner checkpoint with the shipped .proto files and the framing documented in
learner/proto/checkpoint.proto; needs protoc and python3-protobuf (Debian: protobuf-compiler,
python3-protobuf).

  learner/tools/decode_checkpoint.py runs/<id>/checkpoint.pb            # JSON summary
  learner/tools/decode_checkpoint.py --header-text runs/<id>/checkpoint.pb  # whole header

Checks every record's CRC-32 and each replay frame's length; exits 1 naming the first problem.
"""
import argparse
import importlib
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RECORD_TYPES = {1: "HEADER", 2: "REPLAY", 3: "END"}


def load_messages():
    out = tempfile.mkdtemp(prefix="l2f-proto-")
    protos = [os.path.join(ROOT, "common/proto/config.proto"), os.path.join(ROOT, "learner/proto/checkpoint.proto")]
    subprocess.run(["protoc", "-I", os.path.join(ROOT, "common/proto"), "-I", os.path.join(ROOT, "learner/proto"),
                    "--python_out", out] + protos, check=True)
    sys.path.insert(0, out)
    try:
        # Importing checkpoint_pb2 imports config_pb2 too: once loaded, the generated files can go.
        return importlib.import_module("checkpoint_pb2")
    finally:
        sys.path.remove(out)
        shutil.rmtree(out, ignore_errors=True)


def records(data):
    if data[:8] != b"L2FCKPT1":
        raise ValueError("not an l2f checkpoint (bad magic)")
    at, index = 8, 0
    while at < len(data):
        if at + 12 > len(data):
            raise ValueError(f"record {index}: truncated inside a record header")
        kind, size, crc = struct.unpack_from("<III", data, at)
        if kind not in RECORD_TYPES:
            raise ValueError(f"record {index}: unknown type {kind}")
        payload = data[at + 12:at + 12 + size]
        if len(payload) != size:
            raise ValueError(f"record {index}: truncated payload")
        if zlib.crc32(payload) & 0xFFFFFFFF != crc:
            raise ValueError(f"record {index} ({RECORD_TYPES[kind]}): CRC-32 mismatch")
        yield RECORD_TYPES[kind], payload
        at += 12 + size
        index += 1


def replay_summary(pb, payloads):
    """Parses every REPLAY payload as a ReplayRecord and checks their order (checkpoint.proto)."""
    parts = [pb.ReplayRecord.FromString(p) for p in payloads]
    kinds = [r.WhichOneof("part") for r in parts]
    if not kinds or kinds[0] != "header" or kinds[-1] != "end":
        raise ValueError("replay records do not start with a header and finish with an end record")
    order = ["header", "slots", "sampleable", "final_states", "streams", "end"]
    if [order.index(k) for k in kinds] != sorted(order.index(k) for k in kinds):
        raise ValueError("replay records out of order: " + ", ".join(kinds))
    h = parts[0].header
    slots = sum(len(r.slots.flags) for r in parts if r.WhichOneof("part") == "slots")
    sampleable = sum(len(r.sampleable.slots) for r in parts if r.WhichOneof("part") == "sampleable")
    finals = sum(len(r.final_states.values) // 48 for r in parts if r.WhichOneof("part") == "final_states")
    streams = sum(len(r.streams.streams) for r in parts if r.WhichOneof("part") == "streams")
    if (slots, sampleable, finals, streams) != (h.size, h.sampleable, h.final_states, h.streams):
        raise ValueError("replay records hold other counts than their header says")
    rewards = [x for r in parts if r.WhichOneof("part") == "slots" for x in r.slots.rewards]
    return {"format_version": h.format_version, "action_history_length": h.action_history_length,
            "capacity": h.capacity, "size": h.size, "total_added": h.total_added, "sampleable": h.sampleable,
            "final_states": h.final_states, "streams": h.streams, "episodes_cut_short": h.episodes_cut_short,
            "rejections": {e.reason: e.count for e in h.rejections},
            "mean_reward": sum(rewards) / len(rewards) if rewards else None}


def network_summary(network):
    parameters = list(network.parameters)
    return {"input_size": network.input_size, "output_sizes": list(network.output_sizes),
            "parameters": len(parameters), "finite": all(math.isfinite(p) for p in parameters)}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint")
    parser.add_argument("--header-text", action="store_true", help="print the whole header in text format")
    args = parser.parse_args()
    pb = load_messages()
    with open(args.checkpoint, "rb") as f:
        data = f.read()
    try:
        parts = list(records(data))
        if not parts or parts[0][0] != "HEADER":
            raise ValueError("the first record is not the header")
        if parts[-1][0] != "END":
            raise ValueError("no END record (truncated)")
        header = pb.CheckpointHeader.FromString(parts[0][1])
        trailer = pb.CheckpointTrailer.FromString(parts[-1][1])
        replay = [payload for kind, payload in parts if kind == "REPLAY"]
        if trailer.replay_records != len(replay) or trailer.replay_bytes != sum(len(r) for r in replay):
            raise ValueError("the END record's counts differ from the REPLAY records")
    except ValueError as e:
        print(f"{args.checkpoint}: {e}", file=sys.stderr)
        return 1
    if args.header_text:
        print(header)
        return 0
    td3 = header.td3
    summary = {"format_version": header.format_version, "records": len(parts), "replay_records": len(replay),
               "td3": {"critic_updates": td3.critic_updates, "actor_updates": td3.actor_updates,
                       "actor": network_summary(td3.actor), "actor_target": network_summary(td3.actor_target),
                       "critics": [network_summary(c) for c in td3.critics]}}
    if header.HasField("service"):
        s = header.service
        summary["service"] = {"run_id": s.run_id, "inserted_steps": s.inserted_steps,
                              "policy_version": s.policy_version, "sequence_gaps": s.sequence_gaps,
                              "actor_streams": [{"actor_id": a.actor_id, "incarnation": a.incarnation,
                                                 "next_batch_sequence_number": a.next_batch_sequence_number}
                                                for a in s.actor_streams]}
    if header.HasField("trainer"):
        summary["trainer"] = {"run_id": header.trainer.run_id, "environment_steps": header.trainer.environment_steps}
    if replay:
        try:
            summary["replay"] = replay_summary(pb, replay)
        except Exception as e:  # a payload that does not parse raises protobuf's DecodeError
            print(f"{args.checkpoint}: {e}", file=sys.stderr)
            return 1
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
