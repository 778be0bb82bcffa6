#include "l2f/dds/config.hpp"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <system_error>
#include <vector>

namespace l2f::dds {
namespace {

constexpr const char* kUriVariable = "CYCLONEDDS_URI";

std::vector<std::filesystem::path> loopback_candidates() {
  std::vector<std::filesystem::path> candidates;
  // Installed layout: <prefix>/bin/<exe> and <prefix>/share/l2f/cyclonedds/loopback.xml.
  std::error_code error;
  const auto executable = std::filesystem::read_symlink("/proc/self/exe", error);
  if (!error) candidates.push_back(executable.parent_path().parent_path() / "share/l2f/cyclonedds/loopback.xml");
#ifdef L2F_SOURCE_DIR
  candidates.push_back(std::filesystem::path(L2F_SOURCE_DIR) / "deploy/cyclonedds/loopback.xml");
#endif
  return candidates;
}

}  // namespace

std::string loopback_config_uri() {
  std::string searched;
  for (const auto& candidate : loopback_candidates()) {
    std::error_code error;
    if (std::filesystem::is_regular_file(candidate, error)) return "file://" + candidate.string();
    searched += " " + candidate.string();
  }
  throw std::runtime_error("no Cyclone DDS loopback configuration found (looked at" + searched +
                           "); set CYCLONEDDS_URI to deploy/cyclonedds/loopback.xml");
}

std::string ensure_cyclonedds_uri() {
  static std::mutex mutex;
  const std::lock_guard lock(mutex);
  const char* current = std::getenv(kUriVariable);
  if (current != nullptr && *current != '\0') return current;
  const std::string uri = loopback_config_uri();
  if (::setenv(kUriVariable, uri.c_str(), 1) != 0) throw std::runtime_error("setenv CYCLONEDDS_URI failed");
  return uri;
}

}  // namespace l2f::dds
