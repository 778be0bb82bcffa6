// Configuration text (--config files, the run configuration topic's payload): parse, validate,
// and everything derived from a valid config.
#include <string>

#include "l2f/config.hpp"
#include "l2f/idl/transitions.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    auto config = l2f::config::parse_text(std::string(reinterpret_cast<const char*>(data), size), "<fuzz>");
    l2f::config::validate(config);
    (void)l2f::environment_parameters<double>(config.environment());
    (void)l2f::idl::transition_bounds(config);
    (void)l2f::config::environment_hash(config.environment());
  } catch (const l2f::ConfigError&) {
  }
  return 0;
}
