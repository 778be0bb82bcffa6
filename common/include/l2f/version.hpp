// The project version (the checkout's VERSION file) and the commit the binaries were built from
// (cmake/l2f_version.cmake, refreshed at every build; "unknown" outside a git checkout).
#pragma once

namespace l2f {

const char* project_version();
// Short commit hash, with "-modified" when tracked files differed from it.
const char* build_commit();

}  // namespace l2f
