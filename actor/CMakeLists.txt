# l2f::actor: batched quadrotor actors and their adders; executables in apps/.
l2f_folder_library(actor DEPS l2f::learner l2f::idl)
