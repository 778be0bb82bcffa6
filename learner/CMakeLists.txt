# l2f::learner: TD3, replay buffer, checkpoints, trainers; executables in apps/.
l2f_folder_library(learner DEPS l2f::idl)
