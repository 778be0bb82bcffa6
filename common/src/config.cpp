#include "l2f/config.hpp"

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <google/protobuf/text_format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>

#include "l2f/file_io.hpp"

namespace l2f {

const char* termination_name(Termination t) {
  switch (t) {
    case Termination::kNone: return "none";
    case Termination::kPosition: return "position";
    case Termination::kLinearVelocity: return "linear_velocity";
    case Termination::kAngularVelocity: return "angular_velocity";
    case Termination::kPositionErrorIntegral: return "position_error_integral";
    case Termination::kOrientationErrorIntegral: return "orientation_error_integral";
  }
  return "unknown";
}

namespace config {
namespace {

// Collects the parser's messages so the error names line, column and field.
class ErrorCollector : public google::protobuf::io::ErrorCollector {
 public:
  void AddError(int line, int column, const std::string& message) override {
    if (first_line_ < 0) {
      first_line_ = line;
      first_column_ = column;
    }
    text_ << "line " << (line + 1) << ":" << (column + 1) << ": " << message << "; ";
  }
  int first_line() const { return first_line_; }
  int first_column() const { return first_column_; }
  void AddWarning(int line, int column, const std::string& message) override { AddError(line, column, message); }
  std::string text() const { return text_.str(); }

 private:
  std::ostringstream text_;
  int first_line_ = -1;
  int first_column_ = -1;
};

// The name of the field whose value stands at (line, column): the last "name:" before it.
std::string field_before(const std::string& text, int line, int column) {
  std::istringstream lines(text);
  std::string current;
  for (int i = 0; i <= line && std::getline(lines, current); ++i) {
  }
  const std::string head = current.substr(0, std::min<std::size_t>(current.size(), static_cast<std::size_t>(std::max(column, 0))));
  const auto colon = head.find_last_of(':');
  if (colon == std::string::npos) return "";
  std::size_t end = colon;
  while (end > 0 && head[end - 1] == ' ') --end;
  std::size_t begin = end;
  while (begin > 0 && (std::isalnum(static_cast<unsigned char>(head[begin - 1])) || head[begin - 1] == '_')) --begin;
  return head.substr(begin, end - begin);
}

struct Checker {
  std::string prefix;
  void fail(const std::string& field, double value, const char* rule) const {
    std::ostringstream os;
    os << "invalid configuration: " << prefix << "." << field << " = " << value << " (must be " << rule << ")";
    throw ConfigError(os.str());
  }
  void positive(const std::string& field, double v) const {
    if (!(v > 0) || !std::isfinite(v)) fail(field, v, "> 0 and finite");
  }
  void non_negative(const std::string& field, double v) const {
    if (!(v >= 0) || !std::isfinite(v)) fail(field, v, ">= 0 and finite");
  }
  void in_closed(const std::string& field, double v, double lo, double hi, const char* rule) const {
    if (!(v >= lo && v <= hi)) fail(field, v, rule);
  }
};

}  // namespace

RunConfig parse_text(const std::string& text, const std::string& source_name) {
  RunConfig config;
  google::protobuf::TextFormat::Parser parser;
  ErrorCollector errors;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(text, &config)) {
    const std::string field = field_before(text, errors.first_line(), errors.first_column());
    throw ConfigError("cannot parse configuration " + source_name + ": " + errors.text() +
                      (field.empty() ? "" : "(field '" + field + "')"));
  }
  return config;
}

DynamicsConfig load_airframe_file(const std::string& path) {
  const auto text = read_file(path);
  if (!text) throw ConfigError("cannot open airframe file '" + path + "'");
  DynamicsConfig dynamics;
  google::protobuf::TextFormat::Parser parser;
  ErrorCollector errors;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(*text, &dynamics)) {
    const std::string field = field_before(*text, errors.first_line(), errors.first_column());
    throw ConfigError("cannot parse airframe file '" + path + "': " + errors.text() +
                      (field.empty() ? "" : "(field '" + field + "')"));
  }
  EnvironmentConfig environment;
  *environment.mutable_dynamics() = dynamics;
  validate(environment, "airframe '" + path + "'");
  return dynamics;
}

RunConfig load_file(const std::string& path) {
  const auto text = read_file(path);
  if (!text) throw ConfigError("cannot open configuration file '" + path + "'");
  RunConfig config = parse_text(*text, "'" + path + "'");
  validate(config);
  return config;
}

void validate(const EnvironmentConfig& e, const std::string& prefix) {
  const auto& d = e.dynamics();
  Checker c{prefix + ".dynamics"};
  c.positive("mass_kg", d.mass_kg());
  c.positive("gravity_mps2", d.gravity_mps2());
  c.positive("rotor_offset_m", d.rotor_offset_m());
  c.non_negative("thrust_c0_n", d.thrust_c0_n());
  c.non_negative("thrust_c1_n", d.thrust_c1_n());
  c.positive("thrust_c2_n", d.thrust_c2_n());
  c.positive("rotor_torque_constant_m", d.rotor_torque_constant_m());
  c.positive("inertia_xx_kgm2", d.inertia_xx_kgm2());
  c.positive("inertia_yy_kgm2", d.inertia_yy_kgm2());
  c.positive("inertia_zz_kgm2", d.inertia_zz_kgm2());
  c.positive("motor_time_constant_s", d.motor_time_constant_s());
  if (d.has_motor_falling_time_constant_s())
    c.positive("motor_falling_time_constant_s", d.motor_falling_time_constant_s());
  c.positive("dt_s", d.dt_s());
  // Four rotors must be able to lift the vehicle, or no hover throttle exists.
  if (d.thrust_c0_n() + d.thrust_c1_n() + d.thrust_c2_n() < d.mass_kg() * d.gravity_mps2() / 4)
    c.fail("thrust_c2_n", d.thrust_c2_n(), "large enough for full throttle to lift mass_kg");
  {
    const auto& r = e.dynamics_randomization();
    Checker rc{prefix + ".dynamics_randomization"};
    const auto range = [&rc](const char* min_name, double lo, const char* max_name, double hi) {
      rc.positive(min_name, lo);
      rc.positive(max_name, hi);
      if (hi < lo) rc.fail(max_name, hi, ">= its _min");
    };
    range("mass_scale_min", r.mass_scale_min(), "mass_scale_max", r.mass_scale_max());
    range("thrust_scale_min", r.thrust_scale_min(), "thrust_scale_max", r.thrust_scale_max());
    range("motor_rising_time_constant_scale_min", r.motor_rising_time_constant_scale_min(),
          "motor_rising_time_constant_scale_max", r.motor_rising_time_constant_scale_max());
    range("motor_falling_time_constant_scale_min", r.motor_falling_time_constant_scale_min(),
          "motor_falling_time_constant_scale_max", r.motor_falling_time_constant_scale_max());
    range("inertia_scale_min", r.inertia_scale_min(), "inertia_scale_max", r.inertia_scale_max());
    if (r.has_initial_throttle_min() != r.has_initial_throttle_max())
      rc.fail(r.has_initial_throttle_min() ? "initial_throttle_max" : "initial_throttle_min", 0,
              "set together with the other end of the range");
    if (r.has_initial_throttle_min()) {
      rc.in_closed("initial_throttle_min", r.initial_throttle_min(), 0, 1, "in [0, 1]");
      rc.in_closed("initial_throttle_max", r.initial_throttle_max(), 0, 1, "in [0, 1]");
      if (r.initial_throttle_max() < r.initial_throttle_min())
        rc.fail("initial_throttle_max", r.initial_throttle_max(), ">= initial_throttle_min");
    }
  }
  Checker dist{prefix + ".disturbance"};
  dist.non_negative("force_std_n", e.disturbance().force_std_n());
  dist.non_negative("torque_xy_std_nm", e.disturbance().torque_xy_std_nm());
  dist.non_negative("torque_z_std_nm", e.disturbance().torque_z_std_nm());
  Checker n{prefix + ".observation_noise"};
  n.non_negative("position_std_m", e.observation_noise().position_std_m());
  n.non_negative("orientation_std", e.observation_noise().orientation_std());
  n.non_negative("linear_velocity_std_mps", e.observation_noise().linear_velocity_std_mps());
  n.non_negative("angular_velocity_std_radps", e.observation_noise().angular_velocity_std_radps());
  const auto& i = e.initial_state();
  Checker is{prefix + ".initial_state"};
  is.in_closed("hover_start_probability", i.hover_start_probability(), 0, 1, "in [0, 1]");
  is.non_negative("position_range_m", i.position_range_m());
  is.in_closed("max_orientation_angle_rad", i.max_orientation_angle_rad(), 0, M_PI, "in [0, pi]");
  is.non_negative("linear_velocity_range_mps", i.linear_velocity_range_mps());
  is.non_negative("angular_velocity_range_radps", i.angular_velocity_range_radps());
  is.in_closed("motor_throttle", i.motor_throttle(), 0, 1, "in [0, 1]");
  const auto& t = e.termination();
  Checker tc{prefix + ".termination"};
  tc.positive("position_limit_m", t.position_limit_m());
  tc.positive("linear_velocity_limit_mps", t.linear_velocity_limit_mps());
  tc.positive("angular_velocity_limit_radps", t.angular_velocity_limit_radps());
  tc.positive("position_error_integral_threshold", t.position_error_integral_threshold());
  tc.positive("orientation_error_integral_threshold", t.orientation_error_integral_threshold());
  if (t.episode_step_limit() == 0) tc.fail("episode_step_limit", 0, "> 0");
  if (!(t.error_integral_grace_s() >= 0) ||
      !(t.error_integral_grace_s() < t.episode_step_limit() * e.dynamics().dt_s()))
    tc.fail("error_integral_grace_s", t.error_integral_grace_s(), ">= 0 and shorter than the episode");
  if (i.position_range_m() >= t.position_limit_m())
    is.fail("position_range_m", i.position_range_m(), "below termination.position_limit_m");
  Checker r{prefix + ".reward"};
  if (!std::isfinite(e.reward().constant_reward())) r.fail("constant_reward", e.reward().constant_reward(), "finite");
  Checker top{prefix};
  if (e.action_history_length() == 0 || e.action_history_length() > 1024)
    top.fail("action_history_length", e.action_history_length(), "in [1, 1024]");
}

void validate(const RunConfig& config) {
  validate(config.environment(), "environment");
  const auto& t = config.td3();
  Checker c{"td3"};
  for (const auto& [name, net] : {std::pair{"actor", &t.actor()}, std::pair{"critic", &t.critic()}}) {
    Checker nc{std::string("td3.") + name};
    if (net->hidden_layers() < 1 || net->hidden_layers() > 16) nc.fail("hidden_layers", net->hidden_layers(), "in [1, 16]");
    if (net->hidden_width() < 1 || net->hidden_width() > 4096) nc.fail("hidden_width", net->hidden_width(), "in [1, 4096]");
  }
  c.positive("learning_rate", t.learning_rate());
  if (!(t.final_learning_rate_fraction() > 0 && t.final_learning_rate_fraction() <= 1))
    c.fail("final_learning_rate_fraction", t.final_learning_rate_fraction(), "in (0, 1]");
  if (t.learning_rate_decay_end_steps() <= t.learning_rate_decay_start_steps())
    c.fail("learning_rate_decay_end_steps", static_cast<double>(t.learning_rate_decay_end_steps()),
           "> learning_rate_decay_start_steps");
  c.in_closed("final_target_policy_noise_fraction", t.final_target_policy_noise_fraction(), 0, 1, "in [0, 1]");
  if (t.target_policy_noise_decay_end_steps() <= t.target_policy_noise_decay_start_steps())
    c.fail("target_policy_noise_decay_end_steps", static_cast<double>(t.target_policy_noise_decay_end_steps()),
           "> target_policy_noise_decay_start_steps");
  c.in_closed("final_exploration_noise_fraction", t.final_exploration_noise_fraction(), 0, 1, "in [0, 1]");
  if (t.exploration_noise_decay_end_steps() <= t.exploration_noise_decay_start_steps())
    c.fail("exploration_noise_decay_end_steps", static_cast<double>(t.exploration_noise_decay_end_steps()),
           "> exploration_noise_decay_start_steps");
  if (!(t.adam_beta1() >= 0 && t.adam_beta1() < 1)) c.fail("adam_beta1", t.adam_beta1(), "in [0, 1)");
  if (!(t.adam_beta2() >= 0 && t.adam_beta2() < 1)) c.fail("adam_beta2", t.adam_beta2(), "in [0, 1)");
  c.positive("adam_epsilon", t.adam_epsilon());
  if (t.batch_size() < 1) c.fail("batch_size", t.batch_size(), ">= 1");
  if (t.update_shares() < 1 || t.update_shares() > t.batch_size())
    c.fail("update_shares", t.update_shares(), "in [1, td3.batch_size]");
  if (!(t.discount() > 0 && t.discount() <= 1)) c.fail("discount", t.discount(), "in (0, 1]");
  c.in_closed("polyak", t.polyak(), 0, 1, "in [0, 1]");
  if (t.critic_update_interval_steps() < 1) c.fail("critic_update_interval_steps", 0, ">= 1");
  if (t.actor_update_interval_steps() < 1) c.fail("actor_update_interval_steps", 0, ">= 1");
  c.non_negative("target_policy_noise_std", t.target_policy_noise_std());
  c.non_negative("target_policy_noise_clip", t.target_policy_noise_clip());
  c.non_negative("exploration_noise_std", t.exploration_noise_std());
  if (t.replay_capacity() < t.batch_size())
    c.fail("replay_capacity", static_cast<double>(t.replay_capacity()), ">= td3.batch_size");
  c.in_closed("recent_sample_fraction", t.recent_sample_fraction(), 0, 1, "in [0, 1]");
  if (t.recent_sample_fraction() > 0 &&
      (t.recent_sample_window_steps() < 1 || t.recent_sample_window_steps() > t.replay_capacity()))
    c.fail("recent_sample_window_steps", static_cast<double>(t.recent_sample_window_steps()),
           "in [1, td3.replay_capacity] when td3.recent_sample_fraction is above 0");
  const auto& s = config.service();
  Checker sc{"service"};
  if (s.domain_id() > 232) sc.fail("domain_id", s.domain_id(), "in [0, 232]");
  if (s.policy_publish_interval_actor_updates() < 1) sc.fail("policy_publish_interval_actor_updates", 0, ">= 1");
  if (s.deployed_policy_publish_interval_actor_updates() < 1)
    sc.fail("deployed_policy_publish_interval_actor_updates", 0, ">= 1");
  sc.positive("metrics_interval_s", s.metrics_interval_s());
  if (s.checkpoints_kept() < 1) sc.fail("checkpoints_kept", 0, ">= 1");
  if (s.transitions_per_batch() < 1 || s.transitions_per_batch() > 4096)
    sc.fail("transitions_per_batch", s.transitions_per_batch(), "in [1, 4096]");
  if (s.max_ratio_error_steps() < 1) sc.fail("max_ratio_error_steps", 0, ">= 1");
  if (s.transition_steps_in_flight() < 1 || s.transition_steps_in_flight() > 1048576)
    sc.fail("transition_steps_in_flight", s.transition_steps_in_flight(), "in [1, 1048576]");
  sc.positive("heartbeat_interval_s", s.heartbeat_interval_s());
  if (s.heartbeats_missed_for_lost() < 1) sc.fail("heartbeats_missed_for_lost", 0, ">= 1");
  if (s.max_actors() < 1) sc.fail("max_actors", 0, ">= 1");
  if (s.max_envs_per_actor() < 1) sc.fail("max_envs_per_actor", 0, ">= 1");
  if (config.total_steps() < 1) Checker{"run"}.fail("total_steps", 0, ">= 1");
  const auto& selection = config.selection();
  Checker selection_checker{"selection"};
  selection_checker.in_closed("min_survival_rate", selection.min_survival_rate(), 0, 1, "in [0, 1]");
  selection_checker.in_closed("min_airframe_survival_rate", selection.min_airframe_survival_rate(), 0, 1, "in [0, 1]");
  if (selection.min_airframe_survival_rate() > 0 && selection.validation_airframes().empty())
    selection_checker.fail("min_airframe_survival_rate", selection.min_airframe_survival_rate(),
                           "0 when selection.validation_airframes is empty (no airframe to hold to it)");
  for (int i = 0; i < config.selection().validation_airframes_size(); ++i) {
    EnvironmentConfig flown = config.environment();
    *flown.mutable_dynamics() = config.selection().validation_airframes(i);
    validate(flown, "selection.validation_airframes[" + std::to_string(i) + "]");
  }
}

std::string to_text(const RunConfig& config) {
  std::string text;
  google::protobuf::TextFormat::PrintToString(config, &text);
  return text;
}

namespace {
// Sets every unset optional field to its default, recursively, so the serialization of two
// configs that mean the same thing is the same.
void fill_defaults(google::protobuf::Message* message) {
  const auto* descriptor = message->GetDescriptor();
  const auto* reflection = message->GetReflection();
  for (int i = 0; i < descriptor->field_count(); ++i) {
    const auto* field = descriptor->field(i);
    if (field->is_repeated()) continue;
    if (field->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_MESSAGE) {
      fill_defaults(reflection->MutableMessage(message, field));
      continue;
    }
    if (reflection->HasField(*message, field)) continue;
    using F = google::protobuf::FieldDescriptor;
    switch (field->cpp_type()) {
      case F::CPPTYPE_DOUBLE: reflection->SetDouble(message, field, field->default_value_double()); break;
      case F::CPPTYPE_FLOAT: reflection->SetFloat(message, field, field->default_value_float()); break;
      case F::CPPTYPE_INT32: reflection->SetInt32(message, field, field->default_value_int32()); break;
      case F::CPPTYPE_INT64: reflection->SetInt64(message, field, field->default_value_int64()); break;
      case F::CPPTYPE_UINT32: reflection->SetUInt32(message, field, field->default_value_uint32()); break;
      case F::CPPTYPE_UINT64: reflection->SetUInt64(message, field, field->default_value_uint64()); break;
      case F::CPPTYPE_BOOL: reflection->SetBool(message, field, field->default_value_bool()); break;
      case F::CPPTYPE_ENUM: reflection->SetEnum(message, field, field->default_value_enum()); break;
      case F::CPPTYPE_STRING: reflection->SetString(message, field, field->default_value_string()); break;
      default: break;
    }
  }
}
}  // namespace

double linear_decay(double value, double final_fraction, std::uint64_t start, std::uint64_t end, std::uint64_t step) {
  if (final_fraction == 1) return value;
  const double progress = std::clamp((static_cast<double>(step) - static_cast<double>(start)) /
                                         (static_cast<double>(end) - static_cast<double>(start)),
                                     0.0, 1.0);
  return value * (1 - (1 - final_fraction) * progress);
}

double scheduled_exploration_noise_std(const Td3Config& td3, std::uint64_t step) {
  return linear_decay(td3.exploration_noise_std(), td3.final_exploration_noise_fraction(),
                      td3.exploration_noise_decay_start_steps(), td3.exploration_noise_decay_end_steps(), step);
}

std::uint64_t environment_hash(const EnvironmentConfig& environment) {
  EnvironmentConfig filled = environment;
  fill_defaults(&filled);
  // Fields added after policies were saved count only when they differ from the default that
  // reproduces the earlier behaviour, so every earlier snapshot keeps its hash.
  if (filled.termination().error_integral_grace_s() == 0) filled.mutable_termination()->clear_error_integral_grace_s();
  if (!filled.termination().continue_after_error_integral_termination())
    filled.mutable_termination()->clear_continue_after_error_integral_termination();
  std::string bytes;
  {
    google::protobuf::io::StringOutputStream stream(&bytes);
    google::protobuf::io::CodedOutputStream coded(&stream);
    coded.SetSerializationDeterministic(true);
    filled.SerializeToCodedStream(&coded);
  }
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char ch : bytes) {
    h ^= ch;
    h *= 0x100000001b3ULL;
  }
  return h;
}

}  // namespace config

template <typename T>
EnvironmentParameters<T> environment_parameters(const config::EnvironmentConfig& e) {
  EnvironmentParameters<T> P;
  const auto& d = e.dynamics();
  P.dynamics = d.preset() == config::CRAZYFLIE_LEGACY ? crazyflie_legacy_parameters<T>() : crazyflie_2024_parameters<T>();
  auto& q = P.dynamics;
  // A field the file sets overrides the preset; an unset one keeps the preset's value.
  if (d.has_mass_kg()) q.mass_kg = T(d.mass_kg());
  if (d.has_gravity_mps2()) q.gravity_mps2 = T(d.gravity_mps2());
  if (d.has_rotor_offset_m()) {
    const T r = T(d.rotor_offset_m());
    q.rotor_position_m = {{{r, -r, T(0)}, {-r, -r, T(0)}, {-r, r, T(0)}, {r, r, T(0)}}};
  }
  if (d.has_thrust_c0_n()) q.thrust_coefficients_n[0] = T(d.thrust_c0_n());
  if (d.has_thrust_c1_n()) q.thrust_coefficients_n[1] = T(d.thrust_c1_n());
  if (d.has_thrust_c2_n()) q.thrust_coefficients_n[2] = T(d.thrust_c2_n());
  if (d.has_rotor_torque_constant_m()) q.rotor_torque_constant_m = T(d.rotor_torque_constant_m());
  if (d.has_inertia_xx_kgm2()) q.inertia_kgm2[0] = T(d.inertia_xx_kgm2());
  if (d.has_inertia_yy_kgm2()) q.inertia_kgm2[1] = T(d.inertia_yy_kgm2());
  if (d.has_inertia_zz_kgm2()) q.inertia_kgm2[2] = T(d.inertia_zz_kgm2());
  for (int i = 0; i < 3; ++i) q.inverse_inertia[i] = T(1) / q.inertia_kgm2[i];
  if (d.has_motor_time_constant_s()) q.motor_time_constant_s = q.motor_falling_time_constant_s = T(d.motor_time_constant_s());
  if (d.has_motor_falling_time_constant_s()) q.motor_falling_time_constant_s = T(d.motor_falling_time_constant_s());
  q.position_integrand = e.termination().position_integrand() == config::SQUARED_NORM ? ErrorIntegrand::kSquaredNorm
                                                                                     : ErrorIntegrand::kNorm;
  P.dt_s = T(d.dt_s());
  P.force_std_n = T(e.disturbance().force_std_n());
  P.torque_xy_std_nm = T(e.disturbance().torque_xy_std_nm());
  P.torque_z_std_nm = T(e.disturbance().torque_z_std_nm());
  P.position_noise_std_m = T(e.observation_noise().position_std_m());
  P.orientation_noise_std = T(e.observation_noise().orientation_std());
  P.linear_velocity_noise_std_mps = T(e.observation_noise().linear_velocity_std_mps());
  P.angular_velocity_noise_std_radps = T(e.observation_noise().angular_velocity_std_radps());
  const auto& i = e.initial_state();
  P.initial_state.hover_start_probability = T(i.hover_start_probability());
  P.initial_state.position_range_m = T(i.position_range_m());
  P.initial_state.max_orientation_angle_rad = T(i.max_orientation_angle_rad());
  P.initial_state.linear_velocity_range_mps = T(i.linear_velocity_range_mps());
  P.initial_state.angular_velocity_range_radps = T(i.angular_velocity_range_radps());
  P.initial_state.motor_throttle = T(i.motor_throttle());
  const auto& t = e.termination();
  P.termination.position_limit_m = T(t.position_limit_m());
  P.termination.linear_velocity_limit_mps = T(t.linear_velocity_limit_mps());
  P.termination.angular_velocity_limit_radps = T(t.angular_velocity_limit_radps());
  P.termination.error_integral_termination = t.error_integral_termination();
  P.termination.position_error_integral_threshold = T(t.position_error_integral_threshold());
  P.termination.orientation_error_integral_threshold = T(t.orientation_error_integral_threshold());
  P.termination.episode_step_limit = t.episode_step_limit();
  P.termination.error_integral_grace_steps =
      static_cast<std::uint32_t>(std::lround(t.error_integral_grace_s() / e.dynamics().dt_s()));
  P.termination.continue_after_error_integral_termination = t.continue_after_error_integral_termination();
  P.constant_reward = T(e.reward().constant_reward());
  P.zero_reward_on_termination = e.reward().zero_on_termination();
  P.action_history_length = static_cast<int>(e.action_history_length());
  const auto& r = e.dynamics_randomization();
  auto& R = P.randomization;
  R.mass_scale = {T(r.mass_scale_min()), T(r.mass_scale_max())};
  R.thrust_scale = {T(r.thrust_scale_min()), T(r.thrust_scale_max())};
  R.motor_rising_time_constant_scale = {T(r.motor_rising_time_constant_scale_min()),
                                        T(r.motor_rising_time_constant_scale_max())};
  R.motor_falling_time_constant_scale = {T(r.motor_falling_time_constant_scale_min()),
                                         T(r.motor_falling_time_constant_scale_max())};
  R.inertia_scale = {T(r.inertia_scale_min()), T(r.inertia_scale_max())};
  R.randomize_initial_throttle = r.has_initial_throttle_min();
  if (R.randomize_initial_throttle) R.initial_throttle = {T(r.initial_throttle_min()), T(r.initial_throttle_max())};
  return P;
}

template <typename T>
EnvironmentParameters<T> evaluation_parameters(const config::EnvironmentConfig& e) {
  EnvironmentParameters<T> P = environment_parameters<T>(e);
  P.initial_state = InitialStateDistribution<T>{};
  P.initial_state.hover_start_probability = T(0);
  P.termination = TerminationLimits<T>{};
  P.termination.error_integral_termination = false;
  P.randomization = DynamicsRandomization<T>{};
  return P;
}

template EnvironmentParameters<float> environment_parameters<float>(const config::EnvironmentConfig&);
template EnvironmentParameters<double> environment_parameters<double>(const config::EnvironmentConfig&);
template EnvironmentParameters<float> evaluation_parameters<float>(const config::EnvironmentConfig&);
template EnvironmentParameters<double> evaluation_parameters<double>(const config::EnvironmentConfig&);

}  // namespace l2f
