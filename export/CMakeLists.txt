# l2f::export: a policy snapshot (common/proto/policy.proto) as a self-contained C99 header for
# flight controllers, or as Protobuf's JSON; l2f-export is its command line. Pure (no DDS).
# python/l2f_policy.py is the Python reader of the same snapshot (no C++ needed).
l2f_folder_library(export)
