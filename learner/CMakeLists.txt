# l2f::learner: TD3, replay buffer, update schedule, checkpoints, the single-process trainer (on
# l2f::actor's environment loop, keeping the best policy with l2f::evaluator's keeper as
# deploy/train.sh does) and the service core; l2f::learner_dds: its DDS adapters and the
# l2f-learner process (src/dds_*.cpp); executables in apps/.
l2f_folder_library(learner DEPS l2f::actor l2f::evaluator)
