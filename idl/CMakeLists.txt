# l2f::idl (filled in by its issue).
add_library(l2f_idl INTERFACE)
add_library(l2f::idl ALIAS l2f_idl)
target_link_libraries(l2f_idl INTERFACE l2f::common)
