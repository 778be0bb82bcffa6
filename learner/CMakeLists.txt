# l2f::learner (filled in by its issue).
add_library(l2f_learner INTERFACE)
add_library(l2f::learner ALIAS l2f_learner)
target_link_libraries(l2f_learner INTERFACE l2f::common)
