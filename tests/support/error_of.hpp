// The message of the exception of type E that `f` throws, or "" when it throws none (another
// exception type propagates and fails the test): for asserting that bad input is rejected with
// an error that names what is wrong.
#pragma once

#include <string>

namespace l2f::test {

template <typename E, typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

}  // namespace l2f::test
