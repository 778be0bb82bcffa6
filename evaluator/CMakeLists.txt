# l2f::evaluator: evaluation protocol runs, tracking benchmarks, best-policy selection, reports
# and plots; l2f::evaluator_dds: the live evaluator on the policy topic (src/dds_follow.cpp,
# reading policies with the actor's DDS policy source); executables in apps/.
l2f_folder_library(evaluator DEPS l2f::actor DDS_DEPS l2f::actor_dds)
