# l2f::learner: TD3, replay buffer, checkpoints, trainers; executables in apps/.
l2f_folder_library(learner DEPS l2f::idl)
# l2f-train keeps the best validated policy with the evaluator's keeper and chooses the delivered
# policy with its finish_run, the same code as deploy/train.sh (evaluator/include/l2f/evaluator/selection.hpp).
target_link_libraries(l2f-train PRIVATE l2f_evaluator)
