#!/usr/bin/env python3
"""Reads an l2f policy snapshot (policy.pb, common/proto/policy.proto) without the l2f C++ code:
loads it, verifies its format version and CRC-32 checksum, runs the actor's forward pass with
numpy, and checks the embedded test action (idl/WIRE.md has the conventions).

    python3 l2f_policy.py policy.pb          # prints the test action and whether it matches
    python3 l2f_policy.py --help

As a module: policy = l2f_policy.load("policy.pb"); action = policy.act(observation).

Needs numpy (Debian python3-numpy) and protobuf (python3-protobuf). The Python module of
policy.proto is generated at run time with protoc (Debian protobuf-compiler) into a temporary
folder, from --proto, $L2F_POLICY_PROTO, or the policy.proto found beside this file, in the
installed share/l2f/proto, or in the repository's common/proto.
Exit status: 0 the test action matches, 1 a bad or mismatching snapshot, 2 a usage error.
"""
import argparse
import importlib
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

try:
    import numpy as np
except ImportError:
    sys.exit("l2f_policy.py: needs numpy: install the Debian package python3-numpy")
try:
    import google.protobuf  # noqa: F401  (only to name the package when it is missing)
except ImportError:
    sys.exit("l2f_policy.py: needs protobuf: install the Debian package python3-protobuf")

FORMAT_VERSION = 1
# Largest |recomputed - embedded| test-action difference the l2f verifier accepts
# (kTestActionTolerance, common/include/l2f/policy.hpp).
TEST_ACTION_TOLERANCE = 1e-4
TANH, FAST_TANH, RELU, IDENTITY = 0, 1, 2, 3

HERE = os.path.dirname(os.path.abspath(__file__))


class SnapshotError(Exception):
    """A snapshot that must not be flown; the message says why."""


def _proto_path(explicit=None):
    candidates = [explicit, os.environ.get("L2F_POLICY_PROTO"), os.path.join(HERE, "policy.proto"),
                  os.path.join(HERE, "..", "proto", "policy.proto"),
                  os.path.join(HERE, "..", "..", "common", "proto", "policy.proto")]
    for c in candidates:
        if c and os.path.isfile(c):
            return os.path.abspath(c)
    raise SnapshotError("policy.proto not found (give --proto or set L2F_POLICY_PROTO)")


def policy_pb2(proto=None):
    """The generated module of policy.proto (protoc --python_out into a temporary folder)."""
    if "policy_pb2" in sys.modules:
        return sys.modules["policy_pb2"]
    path = _proto_path(proto)
    protoc = shutil.which("protoc")
    if protoc is None:
        raise SnapshotError("protoc not found: install the Debian package protobuf-compiler")
    out = tempfile.mkdtemp(prefix="l2f_policy_pb2_")
    subprocess.run([protoc, "-I", os.path.dirname(path), "--python_out", out, path], check=True)
    sys.path.insert(0, out)
    try:
        return importlib.import_module("policy_pb2")
    finally:
        sys.path.remove(out)
        shutil.rmtree(out, ignore_errors=True)


def canonical_bytes(snapshot):
    """The bytes the checksum covers (policy.proto, checksum_crc32): uint32 LE layer count; per layer
    uint32 LE input_size, output_size, activation; then per layer the float32 LE weights (row-major)
    followed by the biases."""
    out = [struct.pack("<I", len(snapshot.layers))]
    for layer in snapshot.layers:
        out.append(struct.pack("<III", layer.input_size, layer.output_size, layer.activation))
    for layer in snapshot.layers:
        out.append(np.asarray(layer.weights, dtype="<f4").tobytes())
        out.append(np.asarray(layer.biases, dtype="<f4").tobytes())
    return b"".join(out)


def activate(z, activation):
    if activation == TANH:
        return np.tanh(z)
    if activation == FAST_TANH:
        # l2f's FAST_TANH (common/include/l2f/nn/activation.hpp): clamp to [-3, 3], then
        # y (27 + y^2) / (27 + 9 y^2), in float32 as the C++ code computes it.
        y = np.clip(z, np.float32(-3), np.float32(3))
        return y * (np.float32(27) + y * y) / (np.float32(27) + np.float32(9) * (y * y))
    if activation == RELU:
        return np.maximum(z, np.float32(0))
    if activation == IDENTITY:
        return z
    raise SnapshotError("unknown activation %d" % activation)


class Policy:
    """A verified snapshot's actor: act(observation) -> 4 normalized motor actions in [-1, 1]."""

    def __init__(self, snapshot):
        self.snapshot = snapshot
        if not snapshot.HasField("format_version") or snapshot.format_version != FORMAT_VERSION:
            raise SnapshotError("format version %s, this reader knows %d" % (
                snapshot.format_version if snapshot.HasField("format_version") else "missing", FORMAT_VERSION))
        if len(snapshot.layers) == 0:
            raise SnapshotError("no layers")
        self.layers = []
        expected_input = snapshot.layers[0].input_size
        for i, layer in enumerate(snapshot.layers):
            if layer.input_size != expected_input:
                raise SnapshotError("layer %d input size %d != previous output size %d" % (
                    i, layer.input_size, expected_input))
            w = np.asarray(layer.weights, dtype=np.float32)
            b = np.asarray(layer.biases, dtype=np.float32)
            if w.size != layer.input_size * layer.output_size or b.size != layer.output_size:
                raise SnapshotError("layer %d has %d weights and %d biases for %d x %d" % (
                    i, w.size, b.size, layer.output_size, layer.input_size))
            self.layers.append((w.reshape(layer.output_size, layer.input_size), b, layer.activation))
            expected_input = layer.output_size
        checksum = zlib.crc32(canonical_bytes(snapshot)) & 0xFFFFFFFF
        if checksum != snapshot.checksum_crc32:
            raise SnapshotError("checksum mismatch: stored 0x%08x, computed 0x%08x" % (
                snapshot.checksum_crc32, checksum))
        if (len(snapshot.test_observation) != snapshot.observation_size
                or snapshot.observation_size != self.layers[0][0].shape[1]):
            raise SnapshotError("test observation has %d values, observation_size is %d" % (
                len(snapshot.test_observation), snapshot.observation_size))

    def act(self, observation):
        x = np.asarray(observation, dtype=np.float32)
        for w, b, activation in self.layers:
            x = activate(w @ x + b, activation).astype(np.float32)
        return x

    def test_action_difference(self):
        """Largest |computed - embedded| test action."""
        computed = self.act(self.snapshot.test_observation)
        return float(np.max(np.abs(computed - np.asarray(self.snapshot.test_action, dtype=np.float32))))


def load(path, proto=None):
    pb2 = policy_pb2(proto)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise SnapshotError("cannot open policy snapshot %s: %s" % (path, e.strerror))
    snapshot = pb2.PolicySnapshot()
    try:
        snapshot.ParseFromString(data)
    except Exception:
        raise SnapshotError("%s is not a valid PolicySnapshot message (%d bytes)" % (path, len(data)))
    return Policy(snapshot)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policy", help="policy snapshot (policy.pb)")
    parser.add_argument("--proto", help="common/proto/policy.proto to generate the reader from")
    parser.add_argument("--tolerance", type=float, default=TEST_ACTION_TOLERANCE,
                        help="largest accepted |computed - embedded| test action (default: the l2f verifier's)")
    parser.add_argument("--version", action="version", version="l2f_policy.py (policy format %d)" % FORMAT_VERSION)
    args = parser.parse_args(argv)
    try:
        policy = load(args.policy, args.proto)
    except SnapshotError as e:
        print("l2f_policy.py: %s" % e, file=sys.stderr)
        return 1
    s = policy.snapshot
    computed = policy.act(s.test_observation)
    difference = policy.test_action_difference()
    matches = difference <= args.tolerance
    print("run %s version %d, checksum 0x%08x ok" % (s.run_id, s.policy_version, s.checksum_crc32))
    print("test action computed: %s" % " ".join("%.9g" % a for a in computed))
    print("test action embedded: %s" % " ".join("%.9g" % a for a in s.test_action))
    print("max difference %.3g, tolerance %.3g: %s" % (difference, args.tolerance,
                                                       "match" if matches else "MISMATCH"))
    return 0 if matches else 1


if __name__ == "__main__":
    sys.exit(main())
