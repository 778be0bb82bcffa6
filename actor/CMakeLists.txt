# l2f::actor (filled in by its issue).
add_library(l2f_actor INTERFACE)
add_library(l2f::actor ALIAS l2f_actor)
target_link_libraries(l2f_actor INTERFACE l2f::common)
