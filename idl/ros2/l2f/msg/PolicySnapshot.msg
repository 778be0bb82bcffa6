# The l2f policy snapshot (ROS 2 topic /l2f/policy, DDS topic rt/l2f/policy, DDS type
# l2f::msg::dds_::PolicySnapshot_). Same fields, in the same order, as idl/policy.idl, which
# mirrors common/proto/policy.proto. Subscribe with RELIABLE + TRANSIENT_LOCAL + KEEP_LAST 1 to
# get the newest snapshot on joining. Publisher: l2f-learner.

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
# 0 TANH, 1 FAST_TANH (rl-tools fast_tanh), 2 RELU, 3 IDENTITY
uint32[] layer_activations
# Every layer's W row-major [out x in], concatenated in layer order.
float32[] weights
# Every layer's b [out], concatenated in layer order.
float32[] biases
# Observation layout: p [m] (3), R(q) row-major (9), v [m/s] (3), w [rad/s] body (3), action
# history (H x 4, oldest first).
string observation_layout
uint32 observation_size
# One normalized action per motor in [-1, 1], throttle u = (a + 1) / 2, thrust 0.15 u^2 N.
uint32 action_size
string action_meaning
string motor_order
uint32 action_history_length
# Rate the action history advances at [Hz].
float64 action_history_rate_hz
# Tracking: the policy sees clip(p - p_ref, +-position_offset_clip_m) [m] and
# clip(v - v_ref, +-velocity_offset_clip_mps) [m/s].
float64 position_offset_clip_m
float64 velocity_offset_clip_mps
# A test observation and the action this network computes for it; check before flying.
float32[] test_observation
float32[] test_action
# CRC-32 (IEEE 802.3) of the canonical bytes, see common/proto/policy.proto.
uint32 checksum_crc32
# l2f::config::environment_hash of the environment the policy was trained in.
uint64 environment_hash
# Throttle of the exact hover [0, 1] of the trained dynamics.
float64 hover_throttle
