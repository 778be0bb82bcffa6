// Version and build commit (l2f/version.hpp).
#include "l2f/version.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>

namespace l2f {

const char* project_version() { return L2F_PROJECT_VERSION; }

std::string build_commit() {
  std::error_code error;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", error);
  if (error) return "unknown";
  std::ifstream in(exe.parent_path() / "l2f-build-commit");
  std::string commit;
  if (!(in >> commit) || commit.size() > 64) return "unknown";
  return commit;
}

}  // namespace l2f
