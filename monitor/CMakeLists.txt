# l2f::monitor: the process table, the run directory's record of the status and metrics topics,
# and the monitor's loop over a feed; l2f::monitor_dds: the feed over DDS (src/dds_feed.cpp);
# l2f-monitor in apps/. The learner's library gives it the progress line and the learning-curve
# schema (l2f/learner/progress.hpp, l2f/learner/curve.hpp), shared with l2f-train.
l2f_folder_library(monitor DEPS l2f::learner)
