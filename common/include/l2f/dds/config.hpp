// Which Cyclone DDS configuration a process runs with. No l2f process may ever run Cyclone with
// its built-in default (external interface plus multicast, DEVELOPERS.md network rule), so the
// participant factory calls ensure_cyclonedds_uri() before the first participant exists.
#pragma once

#include <string>

namespace l2f::dds {

// file:// URI of the project's deploy/cyclonedds/loopback.xml: first next to an installed
// executable (<prefix>/bin/../share/l2f/cyclonedds/loopback.xml), then in the source tree the
// library was built from. Throws std::runtime_error when neither exists.
std::string loopback_config_uri();

// Leaves a non-empty CYCLONEDDS_URI alone (a deliberate choice such as multihost.xml);
// otherwise sets it to loopback_config_uri(). Returns the value in effect. Thread-safe; the
// environment is written at most once per process. Throws std::runtime_error when unset and
// no loopback configuration can be found (never falls back to Cyclone's default).
std::string ensure_cyclonedds_uri();

}  // namespace l2f::dds
