# The l2f policy snapshot (ROS 2 topic /l2f/policy, DDS topic rt/l2f/policy, DDS type
# l2f::msg::dds_::PolicySnapshot_). Same fields, in the same order and types, as idl/policy.idl,
# which mirrors common/proto/policy.proto (tests/idl/ros2_msg_test.cpp checks it). Subscribe with
# RELIABLE + TRANSIENT_LOCAL + KEEP_LAST 1 to get the newest snapshot on joining. Publisher:
# l2f-learner. Every convention (frames, orderings, checksums, QoS): idl/WIRE.md of the l2f
# repository.

# Activation codes of layer_activations (l2f.policy.LayerActivation).
uint32 TANH=0
# y = clamp(z, -3, 3), then y * (27 + y*y) / (27 + 9 * (y*y)) in float32 (rl-tools fast_tanh).
uint32 FAST_TANH=1
uint32 RELU=2
uint32 IDENTITY=3

# 1; reject versions you do not know.
uint32 format_version
# Training run; never mix versions of different runs.
string run_id
# Rises with every snapshot of a run, never reused.
uint64 policy_version
# Environment steps the learner had ingested when this snapshot was taken.
uint64 training_step
# Layer l (input layer first) is y = activation(W x + b).
uint32[] layer_input_sizes
uint32[] layer_output_sizes
# One activation code (above) per layer.
uint32[] layer_activations
# Every layer's W row-major [out x in], concatenated in layer order.
float32[] weights
# Every layer's b [out], concatenated in layer order.
float32[] biases
# Observation layout: p [m] world frame, z up (3); R(q) row-major, body to world, q = (w, x, y, z)
# (9); v [m/s] world frame (3); w [rad/s] body frame (3); action history (H x 4, oldest first,
# newest last; rl-tools keeps it newest first).
string observation_layout
uint32 observation_size
# One normalized action per motor in [-1, 1], throttle u = (a + 1) / 2, thrust 0.15 u^2 N.
uint32 action_size
string action_meaning
# Motors R0..R3 of docs/reference/FACTS.md section 1.
string motor_order
uint32 action_history_length
# Rate the action history advances at [Hz].
float64 action_history_rate_hz
# Tracking: the policy sees clip(p - p_ref, +-position_offset_clip_m) [m] and
# clip(v - v_ref, +-velocity_offset_clip_mps) [m/s], per axis.
float64 position_offset_clip_m
float64 velocity_offset_clip_mps
# A test observation and the action this network computes for it; check before flying (the l2f
# verifier accepts a difference of at most 1e-4 per value).
float32[] test_observation
float32[] test_action
# CRC-32 (IEEE 802.3, zlib's crc32) of the canonical bytes, see common/proto/policy.proto.
uint32 checksum_crc32
# l2f::config::environment_hash of the environment the policy was trained in (64-bit FNV-1a,
# idl/WIRE.md).
uint64 environment_hash
# Throttle of the exact hover [0, 1] of the trained dynamics. Not the training start: the
# sampled starts begin with the action history at 0 (throttle 0.5).
float64 hover_throttle
