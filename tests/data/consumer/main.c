/* Runs the exported policy's self-test and prints it with the snapshot's identity. */
#include <stdio.h>
#include "l2f_policy.h"

int main(void) {
  const int ok = l2f_policy_self_test();
  printf("run %s version %llu self_test %d\n", L2F_POLICY_RUN_ID, L2F_POLICY_POLICY_VERSION, ok);
  return ok ? 0 : 1;
}
