// The ROS 2 form of the policy topic (idl/ros2/l2f/msg/PolicySnapshot.msg) is idl/policy.idl
// field for field, in order and type; its activation constants are l2f.policy.LayerActivation's;
// and the policy QoS pins data representation XCDR1, which rmw_cyclonedds_cpp expects.
#include <dds/dds.h>
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "l2f/idl/topics.hpp"
#include "../support/policy_idl_fields.hpp"
#include "policy.pb.h"

namespace l2f::idl {
namespace {

using test::Field;
using test::idl_fields;
using test::read_text;

struct Msg {
  std::vector<Field> fields;
  std::map<std::string, std::string> constants;  // name -> value
};

Msg msg_file() {
  Msg msg;
  std::istringstream lines(read_text(std::string(L2F_SOURCE_DIR) + "/idl/ros2/l2f/msg/PolicySnapshot.msg"));
  const std::regex constant(R"(^\s*(\w+)\s+(\w+)\s*=\s*(\S+)\s*$)");
  const std::regex field(R"(^\s*(\w+(\[\])?)\s+(\w+)\s*$)");
  for (std::string line; std::getline(lines, line);) {
    line = line.substr(0, line.find('#'));
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    std::smatch m;
    if (std::regex_match(line, m, constant))
      msg.constants[m[2].str()] = m[3].str();
    else if (std::regex_match(line, m, field))
      msg.fields.push_back({m[1].str(), m[3].str()});
    else
      msg.fields.push_back({"unparsed", line});
  }
  return msg;
}

TEST(Ros2Msg, MatchesTheIdlFieldForFieldInOrderAndType) {
  const auto idl = idl_fields();
  const auto msg = msg_file().fields;
  ASSERT_GE(idl.size(), 20u) << "fields parsed from idl/policy.idl";
  ASSERT_EQ(msg.size(), idl.size()) << "fields in PolicySnapshot.msg vs idl/policy.idl";
  for (std::size_t i = 0; i < idl.size(); ++i) {
    EXPECT_EQ(msg[i].second, idl[i].second) << "field " << i << " name: .msg vs .idl";
    EXPECT_EQ(msg[i].first, idl[i].first) << "field " << i << " (" << idl[i].second << ") type: .msg vs .idl";
  }
}

TEST(Ros2Msg, ActivationConstantsAreTheProtoEnum) {
  const auto constants = msg_file().constants;
  const auto* e = policy::LayerActivation_descriptor();
  ASSERT_EQ(constants.size(), static_cast<std::size_t>(e->value_count())) << "constants in the .msg vs enum values";
  for (int i = 0; i < e->value_count(); ++i) {
    const auto it = constants.find(e->value(i)->name());
    ASSERT_NE(it, constants.end()) << "the .msg lacks the constant " << e->value(i)->name();
    EXPECT_EQ(it->second, std::to_string(e->value(i)->number())) << e->value(i)->name() << ": .msg vs policy.proto";
  }
}

TEST(PolicyQos, PinsXcdr1AndLatestValue) {
  const dds::Qos qos = policy_qos();
  uint32_t n = 0;
  dds_data_representation_id_t* values = nullptr;
  ASSERT_TRUE(dds_qget_data_representation(qos.get(), &n, &values)) << "the policy QoS sets a data representation";
  ASSERT_EQ(n, 1u) << "data representations offered";
  EXPECT_EQ(values[0], DDS_DATA_REPRESENTATION_XCDR1) << "the policy topic's data representation";
  dds_free(values);
  dds_durability_kind_t durability;
  ASSERT_TRUE(dds_qget_durability(qos.get(), &durability));
  EXPECT_EQ(durability, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_history_kind_t history;
  int32_t depth = 0;
  ASSERT_TRUE(dds_qget_history(qos.get(), &history, &depth));
  EXPECT_EQ(history, DDS_HISTORY_KEEP_LAST);
  EXPECT_EQ(depth, 1) << "policy history depth";
}

}  // namespace
}  // namespace l2f::idl
