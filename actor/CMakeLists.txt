# l2f::actor: the environment loop (batched quadrotor actors, their adder, variable source and
# observer interfaces) and the evaluation protocol's rollouts on it; l2f::actor_dds: the DDS
# adder and policy source (src/dds_*.cpp); executables in apps/.
l2f_folder_library(actor)
