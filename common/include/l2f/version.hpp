// The project version (the checkout's VERSION file, compiled in) and the commit the programs
// were built from: build/bin/l2f-build-commit beside the executable, written at every build by
// cmake/l2f_version.cmake and read at run time, so that a new commit relinks nothing; "unknown"
// when the file is missing (a build outside git, or a program copied elsewhere).
#pragma once

#include <string>

namespace l2f {

const char* project_version();
// Short commit hash, with "-modified" when tracked files differed from it at build time.
std::string build_commit();

}  // namespace l2f
