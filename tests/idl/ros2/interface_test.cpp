// The policy topic's ROS 2 interface (idl/ros2/l2f/msg/PolicySnapshot.msg) as ROS 2's own
// interface generators see it: `rosidl generate` (Debian's rosidl-tools) turns the .msg into the
// C++ message and its introspection type support at build time (tests/CMakeLists.txt), and this
// suite reads what they made. Their member list must be idl/policy.idl's, field for field, in
// order and type; the constants must be policy.proto's activation codes; and the DDS type name
// rmw_cyclonedds gives the message must be the one idlc gives idl/policy.idl, or ROS 2
// subscribers and this project's writers would never match. Built as ros2_interface_test
// when the ROS 2 generators are installed (deploy/debian-packages.txt lists them).
#include <gtest/gtest.h>

#include <map>
#include <string>

#include "../../support/policy_idl_fields.hpp"
#include "l2f/msg/policy_snapshot.hpp"
#include "policy.h"
#include "policy.pb.h"
#include "rosidl_typesupport_introspection_cpp/field_types.hpp"
#include "rosidl_typesupport_introspection_cpp/message_introspection.hpp"
#include "rosidl_typesupport_introspection_cpp/message_type_support_decl.hpp"

namespace l2f::idl {
namespace {

namespace ts = rosidl_typesupport_introspection_cpp;

const ts::MessageMembers& members() {
  const rosidl_message_type_support_t* handle = ts::get_message_type_support_handle<l2f::msg::PolicySnapshot>();
  return *static_cast<const ts::MessageMembers*>(handle->data);
}

// A generated member's type in .msg terms ("float32[]").
std::string msg_type(const ts::MessageMember& m) {
  static const std::map<std::uint8_t, std::string> names{
      {ts::ROS_TYPE_FLOAT32, "float32"}, {ts::ROS_TYPE_FLOAT64, "float64"}, {ts::ROS_TYPE_UINT32, "uint32"},
      {ts::ROS_TYPE_UINT64, "uint64"},   {ts::ROS_TYPE_INT32, "int32"},     {ts::ROS_TYPE_INT64, "int64"},
      {ts::ROS_TYPE_STRING, "string"},   {ts::ROS_TYPE_UINT8, "uint8"},     {ts::ROS_TYPE_BOOLEAN, "bool"}};
  const auto it = names.find(m.type_id_);
  const std::string base = it == names.end() ? "ros_type_" + std::to_string(m.type_id_) : it->second;
  // A sequence of unbounded length is what the IDL's sequence<T> is; a fixed array is not.
  if (m.is_array_) return base + (m.is_upper_bound_ || m.array_size_ != 0 ? "[bounded or fixed]" : "[]");
  return base;
}

TEST(Ros2Interface, GeneratedMembersAreTheIdlFieldForFieldInOrderAndType) {
  const auto idl = test::idl_fields();
  const auto& m = members();
  ASSERT_GE(idl.size(), 20u) << "fields parsed from idl/policy.idl";
  ASSERT_EQ(m.member_count_, idl.size()) << "members rosidl generated from the .msg vs fields of idl/policy.idl";
  for (std::uint32_t i = 0; i < m.member_count_; ++i) {
    EXPECT_EQ(std::string(m.members_[i].name_), idl[i].second) << "member " << i << " name: rosidl vs .idl";
    EXPECT_EQ(msg_type(m.members_[i]), idl[i].first) << "member " << i << " (" << idl[i].second << ") type: rosidl vs .idl";
  }
}

TEST(Ros2Interface, DdsTypeNameIsTheIdlcOne) {
  const auto& m = members();
  // rmw_cyclonedds_cpp names a message type <namespace>::dds_::<name>_ (its create_type_name).
  const std::string ros_type = std::string(m.message_namespace_) + "::dds_::" + m.message_name_ + "_";
  EXPECT_EQ(ros_type, std::string(l2f_msg_dds__PolicySnapshot__desc.m_typename))
      << "DDS type name: ROS 2 message vs idlc's idl/policy.idl";
}

TEST(Ros2Interface, GeneratedConstantsAreTheProtoActivationCodes) {
  using Msg = l2f::msg::PolicySnapshot;
  const std::map<std::string, std::uint32_t> generated{
      {"TANH", Msg::TANH}, {"FAST_TANH", Msg::FAST_TANH}, {"RELU", Msg::RELU}, {"IDENTITY", Msg::IDENTITY}};
  const auto* e = policy::LayerActivation_descriptor();
  ASSERT_EQ(generated.size(), static_cast<std::size_t>(e->value_count())) << "generated constants vs enum values";
  for (int i = 0; i < e->value_count(); ++i) {
    const auto it = generated.find(e->value(i)->name());
    ASSERT_NE(it, generated.end()) << "the generated message lacks the constant " << e->value(i)->name();
    EXPECT_EQ(it->second, static_cast<std::uint32_t>(e->value(i)->number())) << e->value(i)->name() << ": rosidl vs policy.proto";
  }
}

}  // namespace
}  // namespace l2f::idl
