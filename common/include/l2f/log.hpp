// One log format for every l2f process: "2026-12-13 19:24:00.123 [learner 0] [info] message".
#pragma once

#include <spdlog/spdlog.h>

#include <string>

namespace l2f {

// Sets the default spdlog logger's format and level ("trace" ... "off"); `role` and `id` name
// the process in every line so interleaved logs of several processes stay readable.
void setup_logging(const std::string& role, const std::string& id = "", const std::string& level = "info");

}  // namespace l2f
