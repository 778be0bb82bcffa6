# l2f::evaluator: evaluation protocol runs, tracking benchmarks, reports and plots; executables in apps/.
l2f_folder_library(evaluator DEPS l2f::actor l2f::actor_dds l2f::idl)
