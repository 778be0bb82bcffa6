// Policy export (export/include/l2f/export/export.hpp): the C99 header and the JSON form.
#include "l2f/export/export.hpp"

#include <google/protobuf/util/json_util.h>

#include <algorithm>
#include <cctype>
#include <cinttypes>
#include <cstdio>
#include <sstream>

#include "l2f/environment.hpp"
#include "l2f/file_io.hpp"
#include "l2f/policy.hpp"
#include "l2f/version.hpp"

namespace l2f::exporter {
namespace {

// A float as a C literal that reads back to the same float: 9 significant digits round-trip
// every float32, and a ".0" keeps an integral value from being an int before its "f".
std::string float_literal(float v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.9g", static_cast<double>(v));
  std::string s = text;
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s + "f";
}

// A double as a C literal (17 significant digits round-trip every double).
std::string double_literal(double v) {
  char text[40];
  std::snprintf(text, sizeof text, "%.17g", v);
  std::string s = text;
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}

// A C string literal: quotes, backslashes and anything outside printable ASCII escaped in
// octal (three digits, so a following digit cannot join the escape).
std::string string_literal(const std::string& text) {
  std::string out = "\"";
  for (unsigned char c : text) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += static_cast<char>(c);
    } else if (c >= 0x20 && c < 0x7F && c != '?') {  // '?' too: no trigraphs
      out += static_cast<char>(c);
    } else {
      char esc[8];
      std::snprintf(esc, sizeof esc, "\\%03o", c);
      out += esc;
    }
  }
  return out + "\"";
}

// The same text as a C comment can hold it ("*/" would end the comment).
std::string comment_text(std::string text) {
  for (std::size_t at = text.find("*/"); at != std::string::npos; at = text.find("*/", at)) text.replace(at, 2, "* /");
  return text;
}

bool is_c_identifier(const std::string& s) {
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) return false;
  return std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isalnum(c) || c == '_'; });
}

std::string upper(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

void float_array(std::ostringstream& out, const std::string& name, const google::protobuf::RepeatedField<float>& v) {
  out << "static const float " << name << "[" << v.size() << "] = {";
  for (int i = 0; i < v.size(); ++i) {
    if (i % 8 == 0) out << "\n   ";
    out << " " << float_literal(v[i]) << (i + 1 < v.size() ? "," : "");
  }
  out << "\n};\n";
}

}  // namespace

Format parse_format(const std::string& name) {
  if (name == "c-header") return Format::kCHeader;
  if (name == "json") return Format::kJson;
  throw ExportError("unknown export format '" + name + "' (known: c-header, json)");
}

std::string c_header(const policy::PolicySnapshot& s, const CHeaderOptions& options) {
  policy::verify_snapshot(s);
  if (!is_c_identifier(options.prefix))
    throw ExportError("C name prefix '" + options.prefix + "' is not a C identifier");
  const std::string p = options.prefix, P = upper(options.prefix);
  const int layers = s.layers_size();
  std::uint32_t widest_hidden = 1;
  for (int l = 0; l + 1 < layers; ++l) widest_hidden = std::max(widest_hidden, s.layers(l).output_size());
  char checksum[16];
  std::snprintf(checksum, sizeof checksum, "0x%08" PRIX32, s.checksum_crc32());
  char environment_hash[24];
  std::snprintf(environment_hash, sizeof environment_hash, "0x%016" PRIX64, s.environment_hash());

  std::ostringstream o;
  o << "/* " << comment_text(p) << ".h: l2f policy snapshot " << comment_text(s.run_id()) << " version "
    << s.policy_version() << " (CRC-32 " << checksum << "), exported by l2f-export " << project_version()
    << (options.source.empty() ? "" : " from " + comment_text(options.source)) << ". Do not edit.\n"
    << " *\n"
    << " * Self-contained C99: weights as static const float arrays (row-major [out][in]), a forward\n"
    << " * pass without allocation that needs only <math.h>, the observation layout as macros, and the\n"
    << " * snapshot's test vector with " << p << "_self_test(), which a controller runs before flying.\n"
    << " * The wire conventions (frames, orderings, checksums) are in idl/WIRE.md of the l2f repository.\n"
    << " *\n"
    << " * Observation (" << s.observation_size() << " floats, layout " << comment_text(s.observation_layout())
    << "):\n"
    << " *   [" << layout::kPosition << ", 3)   position p [m], world frame (z up), relative to the target\n"
    << " *   [" << layout::kRotation << ", 9)   rotation matrix R(q) row-major; R maps body to world, q = (w, x, y, z)\n"
    << " *   [" << layout::kLinearVelocity << ", 3)  linear velocity v [m/s], world frame\n"
    << " *   [" << layout::kAngularVelocity << ", 3)  angular velocity w [rad/s], body frame\n"
    << " *   [" << layout::kActionHistory << ", " << layout::kActionSize * s.action_history_length()
    << ") the last " << s.action_history_length() << " actions (4 each), OLDEST FIRST, newest last, advanced at "
    << s.action_history_rate_hz() << " Hz\n"
    << " * Action: " << comment_text(s.action_meaning()) << ";\n"
    << " *   motors " << comment_text(s.motor_order()) << ".\n"
    << " */\n"
    << "#ifndef " << P << "_H\n#define " << P << "_H\n\n#include <math.h>\n\n";

  o << "/* Identity of the snapshot. */\n"
    << "#define " << P << "_FORMAT_VERSION " << s.format_version() << "u\n"
    << "#define " << P << "_RUN_ID " << string_literal(s.run_id()) << "\n"
    << "#define " << P << "_POLICY_VERSION " << s.policy_version() << "ull\n"
    << "#define " << P << "_TRAINING_STEP " << s.training_step() << "ull\n"
    << "/* CRC-32 (IEEE 802.3) of the canonical bytes, see common/proto/policy.proto. */\n"
    << "#define " << P << "_CHECKSUM_CRC32 " << checksum << "ul\n"
    << "#define " << P << "_ENVIRONMENT_HASH " << environment_hash << "ull\n\n";

  o << "/* Observation layout and constants. */\n"
    << "#define " << P << "_OBSERVATION_LAYOUT " << string_literal(s.observation_layout()) << "\n"
    << "#define " << P << "_OBSERVATION_SIZE " << s.observation_size() << "\n"
    << "#define " << P << "_ACTION_SIZE " << s.action_size() << "\n"
    << "#define " << P << "_OBS_POSITION " << layout::kPosition << "\n"
    << "#define " << P << "_OBS_ROTATION " << layout::kRotation << "\n"
    << "#define " << P << "_OBS_LINEAR_VELOCITY " << layout::kLinearVelocity << "\n"
    << "#define " << P << "_OBS_ANGULAR_VELOCITY " << layout::kAngularVelocity << "\n"
    << "#define " << P << "_OBS_ACTION_HISTORY " << layout::kActionHistory << "\n"
    << "#define " << P << "_ACTION_HISTORY_LENGTH " << s.action_history_length() << "\n"
    << "#define " << P << "_ACTION_HISTORY_RATE_HZ " << double_literal(s.action_history_rate_hz()) << "\n"
    << "#define " << P << "_POSITION_OFFSET_CLIP_M " << double_literal(s.position_offset_clip_m()) << "\n"
    << "#define " << P << "_VELOCITY_OFFSET_CLIP_MPS " << double_literal(s.velocity_offset_clip_mps()) << "\n"
    << "/* Exact hover throttle u of the trained dynamics (action 2u - 1). */\n"
    << "#define " << P << "_HOVER_THROTTLE " << double_literal(s.hover_throttle()) << "\n"
    << "/* Largest |computed - expected| test action the l2f verifier accepts (common/src/policy.cpp). */\n"
    << "#define " << P << "_TEST_TOLERANCE " << float_literal(policy::kTestActionTolerance) << "\n"
    << "#define " << P << "_LAYER_COUNT " << layers << "\n"
    << "#define " << P << "_MAX_HIDDEN_SIZE " << widest_hidden << "\n\n";

  o << "/* Activation codes (l2f.policy.LayerActivation). */\n"
    << "#define " << P << "_TANH 0\n#define " << P << "_FAST_TANH 1\n#define " << P << "_RELU 2\n#define " << P
    << "_IDENTITY 3\n\n";

  for (int l = 0; l < layers; ++l) {
    const auto& L = s.layers(l);
    o << "/* Layer " << l << ": " << L.output_size() << " x " << L.input_size() << ", "
      << nn::activation_name(static_cast<nn::Activation>(L.activation())) << ". */\n";
    float_array(o, p + "_layer" + std::to_string(l) + "_weights", L.weights());
    float_array(o, p + "_layer" + std::to_string(l) + "_biases", L.biases());
  }
  o << "/* The snapshot's test observation and the action its network computes for it. */\n";
  float_array(o, p + "_test_observation", s.test_observation());
  float_array(o, p + "_test_action", s.test_action());

  o << "\n/* f(z) of one activation code. FAST_TANH is l2f's (and rl-tools') rational tanh, evaluated\n"
       " * as l2f's C++ does: y = clamp(z, -3, 3), then y (27 + y^2) / (27 + 9 y^2). */\n"
    << "static inline float " << p << "_activate_(float z, int activation) {\n"
    << "  float y;\n"
    << "  switch (activation) {\n"
    << "    case " << P << "_TANH: return tanhf(z);\n"
    << "    case " << P << "_FAST_TANH:\n"
    << "      y = z < -3.0f ? -3.0f : (z > 3.0f ? 3.0f : z);\n"
    << "      return y * (27.0f + y * y) / (27.0f + 9.0f * (y * y));\n"
    << "    case " << P << "_RELU: return z > 0.0f ? z : 0.0f;\n"
    << "    default: return z;\n"
    << "  }\n"
    << "}\n\n"
    << "/* y = f(W x + b) of one layer, W row-major [out][in]. Eight partial sums per row let a compiler\n"
       " * vectorize without -ffast-math; the C++ runtime sums in another order, which moves a result\n"
       " * by a few float ulps, far below " << P << "_TEST_TOLERANCE. */\n"
    << "static inline void " << p
    << "_dense_(const float *W, const float *b, int out, int in, int activation, const float *x,\n"
    << "    float *y) {\n"
    << "  int o, i, k;\n"
    << "  for (o = 0; o < out; ++o) {\n"
    << "    const float *w = W + (long)o * in;\n"
    << "    float acc[8] = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};\n"
    << "    float sum;\n"
    << "    for (i = 0; i + 8 <= in; i += 8)\n"
    << "      for (k = 0; k < 8; ++k) acc[k] += w[i + k] * x[i + k];\n"
    << "    sum = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));\n"
    << "    for (; i < in; ++i) sum += w[i] * x[i];\n"
    << "    y[o] = " << p << "_activate_(sum + b[o], activation);\n"
    << "  }\n"
    << "}\n\n";

  o << "/* The policy: observation in, " << s.action_size()
    << " normalized motor actions in [-1, 1] out. No allocation; reentrant. */\n"
    << "static inline void " << p << "_act(const float observation[" << P << "_OBSERVATION_SIZE], float action["
    << P << "_ACTION_SIZE]) {\n";
  if (layers >= 2) o << "  float h0[" << P << "_MAX_HIDDEN_SIZE];\n";
  if (layers >= 3) o << "  float h1[" << P << "_MAX_HIDDEN_SIZE];\n";
  for (int l = 0; l < layers; ++l) {
    const auto& L = s.layers(l);
    const std::string in = l == 0 ? "observation" : (l % 2 == 1 ? "h0" : "h1");
    const std::string out = l + 1 == layers ? "action" : (l % 2 == 0 ? "h0" : "h1");
    o << "  " << p << "_dense_(" << p << "_layer" << l << "_weights, " << p << "_layer" << l << "_biases, "
      << L.output_size() << ", " << L.input_size() << ", " << static_cast<int>(L.activation()) << ", " << in << ", "
      << out << ");\n";
  }
  o << "}\n\n"
    << "/* 1 when " << p << "_act reproduces the snapshot's test action within " << P
    << "_TEST_TOLERANCE, else 0. */\n"
    << "static inline int " << p << "_self_test(void) {\n"
    << "  float action[" << P << "_ACTION_SIZE];\n"
    << "  int i;\n"
    << "  " << p << "_act(" << p << "_test_observation, action);\n"
    << "  for (i = 0; i < " << P << "_ACTION_SIZE; ++i)\n"
    << "    if (!(fabsf(action[i] - " << p << "_test_action[i]) <= " << P << "_TEST_TOLERANCE)) return 0;\n"
    << "  return 1;\n"
    << "}\n\n"
    << "#endif /* " << P << "_H */\n";
  return o.str();
}

std::string json(const policy::PolicySnapshot& snapshot) {
  policy::verify_snapshot(snapshot);
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.always_print_primitive_fields = true;
  options.preserve_proto_field_names = true;
  std::string out;
  const auto status = google::protobuf::util::MessageToJsonString(snapshot, &out, options);
  if (!status.ok()) throw ExportError("cannot print the policy snapshot as JSON: " + status.ToString());
  return out;
}

void write_export(const std::string& policy_path, Format format, const std::string& out_path,
                  const CHeaderOptions& options) {
  const policy::PolicySnapshot snapshot = policy::load_snapshot(policy_path);
  CHeaderOptions named = options;
  if (named.source.empty()) named.source = policy_path;
  const std::string text = format == Format::kCHeader ? c_header(snapshot, named) : json(snapshot);
  try {
    write_file_atomically(out_path, text);
  } catch (const AtomicWriteError& e) {
    throw ExportError(std::string("cannot write the export: ") + e.what());
  }
}

}  // namespace l2f::exporter
