// The members of idl/policy.idl's PolicySnapshot_ with their types in ROS 2 .msg terms, for the
// tests that hold the ROS 2 forms of the policy topic to it (tests/idl/ros2_*).
#pragma once

#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace l2f::test {

using Field = std::pair<std::string, std::string>;  // (type in .msg terms, name)

inline std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The members of struct PolicySnapshot_ in idl/policy.idl, types mapped to .msg names.
inline std::vector<Field> idl_fields() {
  std::string text = std::regex_replace(read_text(std::string(L2F_SOURCE_DIR) + "/idl/policy.idl"),
                                        std::regex("//[^\n]*"), "");
  const auto open = text.find("struct PolicySnapshot_");
  const auto body_start = text.find('{', open);
  const auto body_end = text.find('}', body_start);
  if (open == std::string::npos || body_start == std::string::npos || body_end == std::string::npos) return {};
  const std::map<std::string, std::string> types{{"uint32", "uint32"}, {"uint64", "uint64"}, {"string", "string"},
                                                  {"float", "float32"}, {"double", "float64"}};
  std::vector<Field> fields;
  std::istringstream members(text.substr(body_start + 1, body_end - body_start - 1));
  const std::regex member(R"(^\s*(sequence\s*<\s*(\w+)\s*>|\w+)\s+(\w+)\s*$)");
  for (std::string decl; std::getline(members, decl, ';');) {
    if (decl.find_first_not_of(" \t\n") == std::string::npos) continue;
    std::smatch m;
    if (!std::regex_match(decl, m, member)) {
      fields.push_back({"unparsed", decl});
      continue;
    }
    const bool sequence = m[2].matched;
    const std::string base = sequence ? m[2].str() : m[1].str();
    const auto t = types.find(base);
    fields.push_back({(t == types.end() ? "unknown:" + base : t->second) + (sequence ? "[]" : ""), m[3].str()});
  }
  return fields;
}

}  // namespace l2f::test
