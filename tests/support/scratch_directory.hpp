// Scratch directories of a test process. A test's files go to an empty <temp>/<name>-<pid>, and
// the directory goes when the test that made it ends, unless that test failed: a failed test's
// files are kept for the reader, and the path is printed. One made outside a test (a suite's
// SetUpTestSuite, say) goes at the end of the program, unless something failed.
//
// Every test executable links scratch_directory.cpp, which registers the GoogleTest listener
// that removes them (tests/CMakeLists.txt).
#pragma once

#include <string>

namespace l2f::test {

// The current test's <temp>/<name>-<pid>: made empty (any earlier content removed) at the test's
// first request for `name`, the same directory with its files at later ones; removed at the end
// of the test if it passes.
std::string scratch_directory(const std::string& name);

}  // namespace l2f::test
