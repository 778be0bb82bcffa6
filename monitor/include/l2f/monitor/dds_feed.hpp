// The monitor's feed over DDS (monitor/src/dds_feed.cpp): readers of the status and metrics
// topics of one domain, whose samples pass the wire converters' checks before they become
// Heartbeat and MetricsSample values. This header stays free of DDS types, so that the process
// and the loop see only MonitorFeed.
#pragma once

#include <cstdint>
#include <memory>

#include "l2f/monitor/feed.hpp"

namespace l2f::monitor {

// Joins `domain_id` (the participant's configuration as everywhere, l2f/dds/config.hpp). Throws
// std::runtime_error when DDS refuses.
std::unique_ptr<MonitorFeed> open_dds_feed(std::uint32_t domain_id);

}  // namespace l2f::monitor
