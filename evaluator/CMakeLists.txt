# l2f::evaluator (filled in by its issue).
add_library(l2f_evaluator INTERFACE)
add_library(l2f::evaluator ALIAS l2f_evaluator)
target_link_libraries(l2f_evaluator INTERFACE l2f::common)
